"""Do the committed experiment results reproduce on the code as it is now?

For every ``results/*/config.json`` written by ``nacjax experiment`` (or the folders
named), run the scenario again with the recorded config (every field that differs
from today's default passed as an override, so a default changed since keeps the
recorded value) into a temporary folder, and compare each number of the new
``metrics.json`` with the committed one (``wall_s`` left out). Writes
``OUT/reproduce.json`` and ``OUT/reproduce.md``: per folder the largest relative
difference, where it is, the run's wall time, the instruction set the folder was
recorded on (its ``config.json``'s ``machine``; folders older than that field say "not
recorded") beside the one the rerun ran on (``nacjax.storage.machine()``), and a
verdict.

    python scripts/reproduce.py --out benchmarks/results/DATE-DEVICE-reproduce
    python scripts/reproduce.py --out OUT --only pendulum-friction baxter-exp1 --jobs 2

**The band.** Another instruction set (AVX2 against AVX-512) compiles other XLA:CPU
code and rounds float32 otherwise, so a result is reproduced within a band, not bit for
bit: a folder is *within* when the largest relative difference of its error norms (ℓ2,
ℓ∞, window Frobenius norms: the numbers its tables quote) is at most ``--band``
(default 1e-3), *identical* when no number differs, else *outside*; the exit status is
1 when a folder is outside or its run failed. Why 1e-3: the calibrated-plant folders,
recorded on AVX2 and rerun on AVX-512, differ by at most 4.6e-4 (baxter-exp2, one
window's Frobenius norm of one extra reference), the others by 3e-5 or less
(``benchmarks/results/2026-12-24-cpu-2core-reproduce/``): the band is about twice the
largest measured spread and 50 times below the smallest change of the rollouts that
amplify rounding (5 % and more: the ideal-plant and tuned runs, kept as a study in
``studies/ideal_plant/``, not as results). A folder may state its own band in a
``band.json`` beside its metrics, ``{"band": 0.01, "measured": PATH}``, only with the
committed record (``PATH``) of the measurement that justifies it.

A full run leaves out the comparison's folders (``results/compare-*``: over an hour on 2
cores each); ``--only compare-baxter`` reruns one. ``--jobs N`` runs N folders at once,
each in its own process. ``--set FIELD=VALUE``
overrides the recorded config in every rerun (``--set run.physics=c`` asks how far
the MuJoCo C physics is from a result recorded under MJX). ``--keep DIR`` saves each
new ``metrics.json`` (and ``machine.json``, what it ran on); ``--compared DIR`` runs
nothing and gives the verdicts of such a folder against the committed metrics.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime
import json
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nacjax.precision import full_float32_by_default
from nacjax.storage import machine

ROOT = Path(__file__).resolve().parents[1]
IGNORED = {"wall_s"}
BAND = 1e-3  # relative, on error norms: the docstring says why
# scenarios a full run leaves out (named in --only, they run): what they cost
LONG = {"baxter-compare": "the comparison, `nacjax compare`: over an hour on 2 cores"}
# fields added after some results were recorded: what was in effect before they existed
# (no dead-zone width: a dead zone was not selectable; no drive: every Baxter scenario
# was the ideal plant of eq. 1; no physics: every plant was stepped by MJX)
ABSENT = {"dead_zone": 0.0, "drive": "ideal", "physics": "mjx"}


def recorded(folder: Path) -> tuple[str, dict] | None:
    """``(scenario, overrides)`` of an experiment folder, ``None`` for other results.

    ``config.json`` holds the config by section (or, written by earlier versions, as
    flat names); the overrides are the fields that differ from today's defaults, by path.
    """
    path = folder / "config.json"
    if not path.exists():
        return None
    saved = json.loads(path.read_text())
    if "scenario" not in saved or not (folder / "metrics.json").exists():
        return None
    from nacjax.scenario.fields import flatten, get, paths, resolve
    from nacjax.scenario.registry import registered

    default = registered()[saved["scenario"]].config()
    known = set(paths(default))
    absent = {resolve(default, k): v for k, v in ABSENT.items() if _resolves(default, k)}
    config = {**absent, **{resolve(default, k): v for k, v in flatten(saved["config"]).items()}}
    overrides = {}
    for field, value in config.items():
        assert field in known, field  # a field removed since fails here, by name
        now = get(default, field)
        if value != (list(now) if isinstance(now, tuple) else now):
            overrides[field] = value
    return saved["scenario"], overrides


def isa(machine_name: str | None) -> str:
    """The vector extensions a ``machine()`` string names (``avx2``, ``avx512f``)."""
    found = re.search(r"\((avx\w*|baseline)\)", machine_name or "")
    return found.group(1) if found else "not recorded"


def recorded_on(folder: Path) -> str | None:
    """The machine a folder's ``config.json`` says it was made on, ``None`` where it
    predates that field."""
    return json.loads((folder / "config.json").read_text()).get("machine")


def band_of(folder: Path, default: float) -> tuple[float, str]:
    """The folder's band and where it comes from: its ``band.json`` (which must name
    the committed record of the measurement behind it) or ``--band``."""
    path = folder / "band.json"
    if not path.exists():
        return default, "--band"
    saved = json.loads(path.read_text())
    measured = saved.get("measured")
    if (
        not isinstance(saved.get("band"), int | float)
        or not measured
        or not (ROOT / measured).exists()
    ):
        raise SystemExit(
            f"{path}: a folder's own band needs its number and the committed record that "
            'measured it ({"band": 0.01, "measured": "benchmarks/results/..."})'
        )
    return float(saved["band"]), measured


def verdict(row: dict) -> str:
    """``identical``, ``within`` or ``outside`` the row's band, or why there is none."""
    if "error" in row:
        return "failed"
    if row["n_error_norms"] == 0:
        return "no error norms"
    if row["max_rel_diff"] == 0.0:
        return "identical"
    return "within" if row["max_rel_diff_error_norms"] <= row["band"] else "outside"


def _resolves(config, name: str) -> bool:
    from nacjax.experiments import ConfigError
    from nacjax.scenario.fields import resolve

    try:
        resolve(config, name)
    except ConfigError:
        return False
    return True


def _numbers(tree, path=""):
    """``{path: float}`` of every number in a JSON tree."""
    out = {}
    if isinstance(tree, dict):
        for k, v in tree.items():
            if k not in IGNORED:
                out.update(_numbers(v, f"{path}.{k}" if path else k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out.update(_numbers(v, f"{path}[{i}]"))
    elif isinstance(tree, bool):
        out[path] = float(tree)
    elif isinstance(tree, int | float):
        out[path] = float(tree)
    return out


def _is_error_norm(key: str) -> bool:
    """The tracking errors themselves (ℓ2, ℓ∞, window Frobenius norms), not numbers
    derived from them (an improvement in percent is unbounded near zero)."""
    return any(f".{k}[" in key for k in ("l2", "linf", "frobenius")) and "improvement" not in key


def headline(m: dict) -> str:
    """The number a reader takes from a folder: the last window's Frobenius error of
    systems I / II, or the mean ℓ2 improvement over PD."""
    if "systems" in m:
        return "I/II {:.2f}/{:.2f} rad".format(
            *(m["systems"][s]["frobenius"][-1] for s in ("I", "II"))
        )
    if "improvement_percent" in m:
        l2 = m["improvement_percent"]["l2"]
        return f"{sum(l2) / len(l2):.1f} %"
    return "—"


def compare(old: dict, new: dict) -> dict:
    """Largest relative difference over the numbers both hold (all of them, and the
    error norms alone), and what is missing."""
    a, b = _numbers(old), _numbers(new)
    by_norm = {
        k: abs(a[k] - b[k]) / max(abs(a[k]), abs(b[k]), 1e-30)
        for k in set(a) & set(b)
        if _is_error_norm(k) and math.isfinite(a[k]) and math.isfinite(b[k])
    }
    norms = list(by_norm.values())
    largest = sorted(by_norm, key=lambda k: -by_norm[k])[:5]
    worst, where, n = 0.0, None, 0
    for key in sorted(set(a) & set(b)):
        x, y = a[key], b[key]
        if math.isnan(x) and math.isnan(y) or x == y:
            n += 1
            continue
        rel = abs(x - y) / max(abs(x), abs(y), 1e-30)
        n += 1
        if rel > worst:
            worst, where = rel, f"{key}: {x:.6g} -> {y:.6g}"
    return {
        "headline": {"committed": headline(old), "now": headline(new)},
        "max_rel_diff_error_norms": max(norms, default=0.0),
        "n_error_norms": len(norms),
        "median_rel_diff_error_norms": float(sorted(norms)[len(norms) // 2]) if norms else 0.0,
        "largest_error_norm_diffs": [
            {"key": k, "committed": a[k], "now": b[k], "rel": by_norm[k]} for k in largest
        ],
        "max_rel_diff": worst,
        "where": where,
        "n_compared": n,
        "only_committed": sorted(set(a) - set(b))[:10],
        "only_new": sorted(set(b) - set(a))[:10],
    }


KEEP: Path | None = None
EXTRA: dict = {}
PRECISION = ""
DEFAULT_BAND = BAND


def _judged(folder: Path, row: dict, ran_on: str | None) -> dict:
    """The row with where each side ran, its band and its verdict."""
    band, band_from = band_of(folder, DEFAULT_BAND)
    made_on = recorded_on(folder)
    row = {
        **row,
        "recorded_on": made_on,
        "recorded_isa": isa(made_on),
        "ran_on": ran_on,
        "ran_isa": isa(ran_on),
        "band": band,
        "band_from": band_from,
    }
    return {**row, "verdict": verdict(row)}


def _compared(folder: Path, kept: Path) -> dict:
    """A finished run's kept metrics against the committed ones (no run)."""
    scenario, overrides = recorded(folder)
    new = json.loads((kept / f"{folder.name}.json").read_text())
    old = json.loads((folder / "metrics.json").read_text())
    row = {"folder": str(folder.relative_to(ROOT)), "scenario": scenario}
    wall = new.get("wall_s")
    wall = round(wall, 1) if isinstance(wall, float) else "—"
    ran_on = None  # what the kept run ran on: its machine.json, or the report beside it
    for where in (kept / "machine.json", kept.parent / "reproduce.json"):
        if ran_on is None and where.exists():
            ran_on = json.loads(where.read_text()).get("machine")
    row = {**row, "overrides": overrides, "wall_s": wall, **compare(old, new)}
    return _judged(folder, row, ran_on)


def _one(folder: Path) -> dict:
    scenario, overrides = recorded(folder)
    overrides = {**overrides, **EXTRA}
    with tempfile.TemporaryDirectory() as tmp:
        code = (
            "import json, sys; from nacjax import experiments; "
            "experiments.run_experiment(sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), "
            "progress=False)"
        )
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", code, scenario, tmp, json.dumps(overrides)],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        row = {"folder": str(folder.relative_to(ROOT)), "scenario": scenario}
        row.update({"overrides": overrides, "wall_s": round(wall, 1)})
        if proc.returncode:
            return _judged(folder, {**row, "error": proc.stderr[-2000:]}, machine())
        new = json.loads((Path(tmp) / "metrics.json").read_text())
    old = json.loads((folder / "metrics.json").read_text())
    if KEEP is not None:  # the new metrics, for a comparison across code versions
        (KEEP / f"{folder.name}.json").write_text(json.dumps(new, indent=1) + "\n")
    return _judged(folder, {**row, **compare(old, new)}, machine())


def _arguments(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--only", nargs="*", help="folder names under results/ (default: all)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument(
        "--band",
        type=float,
        default=BAND,
        help="largest relative difference of the error norms that reproduces (default "
        "%(default)g: twice the largest spread measured across instruction sets)",
    )
    ap.add_argument("--keep", type=Path, help="also save each new metrics.json here")
    ap.add_argument(
        "--compared", type=Path, help="no runs: compare the metrics a --keep folder holds"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override the recorded config in every rerun (repeatable)",
    )
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = _arguments(argv)
    global KEEP, PRECISION, DEFAULT_BAND
    PRECISION = full_float32_by_default()  # as the commands run; the reruns inherit it
    KEEP, DEFAULT_BAND = args.keep, args.band
    for item in args.set:
        field, _, value = item.partition("=")
        try:
            EXTRA[field] = json.loads(value)
        except json.JSONDecodeError:
            EXTRA[field] = value
    if KEEP is not None:
        KEEP.mkdir(parents=True, exist_ok=True)
        (KEEP / "machine.json").write_text(json.dumps({"machine": machine()}) + "\n")
    folders = sorted(p for p in (ROOT / "results").iterdir() if p.is_dir())
    if args.only:
        folders = [ROOT / "results" / n for n in args.only]
    todo = [f for f in folders if recorded(f) is not None]
    skipped = [f.name for f in folders if f not in todo]
    long = (
        {} if args.only else {f.name: LONG[recorded(f)[0]] for f in todo if recorded(f)[0] in LONG}
    )
    todo = [f for f in todo if f.name not in long]
    print(f"{len(todo)} experiment folders; not experiments: {', '.join(skipped) or 'none'}")
    for name, why in long.items():
        print(f"left out: {name} ({why}; --only {name} runs it)")
    rows = []
    if args.compared is not None:
        todo = [f for f in todo if (args.compared / f"{f.name}.json").exists()]
    work = _one if args.compared is None else (lambda f: _compared(f, args.compared))
    with cf.ThreadPoolExecutor(args.jobs) as pool:
        for row in pool.map(work, todo):
            rows.append(row)
            what = row.get("error", "").splitlines()[-1:] or [
                f"error norms {row['max_rel_diff_error_norms']:.3g}, band {row['band']:g}; "
                f"max rel diff {row['max_rel_diff']:.3g} ({row['where']})"
            ]
            isas = f"{row['recorded_isa']} -> {row['ran_isa']}"
            print(f"{row['folder']}: {row['verdict']}: {what[0]} [{isas}, {row['wall_s']} s]")
    import jax

    report = {
        "date": datetime.date.today().isoformat(),
        "command": "python scripts/reproduce.py " + " ".join(argv or sys.argv[1:]),
        "machine": machine(),
        "isa": isa(machine()),
        "jax": jax.__version__,
        "device": str(jax.devices()[0].device_kind),
        "matmul_precision": PRECISION,
        "band": args.band,
        "rows": rows,
        "not_experiments": skipped,
        "left_out": long,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "reproduce.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.out / "reproduce.md").write_text(_markdown(report))
    bad = [r["folder"] for r in rows if r["verdict"] not in ("identical", "within")]
    print(f"{len(rows) - len(bad)} of {len(rows)} folders reproduce within their band", end="")
    print(f"; not: {', '.join(bad)}" if bad else "")
    return 1 if bad else 0


def _markdown(report: dict) -> str:
    rows, skipped = report["rows"], report["not_experiments"]
    lines = [
        f"# Committed experiment results rerun ({report['date']})",
        "",
        f"`{report['command']}` — {report['machine']}, jax {report['jax']}, "
        f"{report['device']}. Each folder's scenario rerun with its recorded config; every "
        "number of `metrics.json` (but `wall_s`) compared with the committed one. A folder "
        "reproduces when the largest relative difference of its error norms is within its "
        f"band (`--band` {report['band']:g} unless its `band.json` says otherwise).",
        "",
        "| folder | verdict (band) | instruction set: recorded → rerun | headline (last "
        "window's Frobenius error of systems I/II, or mean ℓ2 improvement over PD), "
        "committed → now | error norms: max / median relative difference | all numbers: "
        "max | where | numbers | wall s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        judged = f"{r['verdict']} ({r['band']:g})"
        isas = f"{r['recorded_isa']} → {r['ran_isa']}"
        if "error" in r:
            lines.append(
                f"| {r['folder']} | {judged} | {isas} | | failed | | "
                f"{r['error'].splitlines()[-1]} | | {r['wall_s']} |"
            )
        else:
            h = r["headline"]
            lines.append(
                f"| {r['folder']} | {judged} | {isas} | {h['committed']} → {h['now']} | "
                f"{r['max_rel_diff_error_norms']:.3g} / "
                f"{r['median_rel_diff_error_norms']:.3g} | {r['max_rel_diff']:.3g} | "
                f"{r['where'] or '—'} | {r['n_compared']} | {r['wall_s']} |"
            )
    lines += ["", "The largest relative differences of error norms, per folder:", ""]
    for r in rows:
        diffs = ", ".join(
            f"`{d['key']}` {d['committed']:.4g} → {d['now']:.4g} ({100 * d['rel']:.2f} %)"
            for d in r.get("largest_error_norm_diffs", [])
        )
        lines.append(f"- {r['folder']}: {diffs or '—'}")
    lines += ["", f"Not experiment folders (not rerun here): {', '.join(skipped) or 'none'}."]
    for name, why in report["left_out"].items():
        lines.append(f"Left out: {name} ({why}; `--only {name}` reruns it).")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
