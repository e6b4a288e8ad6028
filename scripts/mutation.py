"""Mutation testing of the control code: would the tests see a wrong controller, law,
plant step or slow update?

Two steps, so the mutants can be run where there are many cores:

    pip install cosmic-ray==8.7.0   # only for `generate`
    python scripts/mutation.py generate --out OUT        # OUT/mutants.json
    python scripts/mutation.py run --mutants OUT/mutants.json --workers 14 --out OUT
    python scripts/mutation.py merge A/mutation.json B/mutation.json --out OUT

``run --shard i/k`` takes every k-th mutant, ``--skip REPORT`` leaves out the mutants a
report already decided, ``merge`` joins the shards into one report.

``generate`` enumerates the mutants with cosmic-ray's mutation engine (its
operators, one mutant per site and operator) over ``MODULES`` and stores each
mutated module's source. ``run`` needs no cosmic-ray: each worker owns a copy of
the repository, writes one mutant into it, runs that module's tests
(``TESTS``) and restores it; a mutant is *killed* when the tests fail (or time
out), *survives* when they pass. Writes ``OUT/mutation.json`` (every mutant with
its outcome and diff) and ``OUT/mutation.md`` (kill rate per module, each
survivor). The un-mutated tree must pass every test command first.

Scope: the functions that compute (the controllers, the laws, saturation and the
fault guard, the plant step, the buffer, spline, slow update and the slow loop).
Validation-only functions, default values of configs and progress printing are
left out (``SKIP_DEFINITIONS``): their tests are the error-message tests, and a
changed default is no wrong controller. Operators: each arithmetic, comparison
and boolean site replaced once by its natural opposite (+/−, ×/÷, < / >=, and/or,
True/False, ``not`` added), every number literal ±1, loops that never run.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime
import difflib
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the tests each module's mutants are run against, in stages (pytest arguments): a
# mutant is killed at the first stage that fails, so the quick, targeted tests come
# first and the slow closed-loop and Baxter ones run only for what survives them. The
# controller's set leaves out the closed-loop Baxter PD test (its MJX program
# recompiles for every mutant; the PD law has its own reference test) and the
# slow-update tests
_CONTROL = (
    "tests/test_control_references.py tests/test_controllers.py tests/test_safety.py"
    " -k 'not on_baxter and not slow_update and not prox'"
)
_ONLINE = "tests/test_online.py tests/test_metrics.py"
TESTS = {
    "nacjax/controllers/adaptive.py": (_CONTROL,),
    "nacjax/controllers/pd_baseline.py": (_CONTROL,),
    "nacjax/controllers/guards.py": (_CONTROL,),
    "nacjax/controllers/build.py": (_CONTROL,),
    "nacjax/adaptation/laws.py": (f"{_CONTROL} tests/test_lyapunov.py",),
    "nacjax/adaptation/config.py": (_CONTROL,),
    "nacjax/adaptation/registry.py": (_CONTROL,),
    "nacjax/adaptation/covariance.py": ("tests/test_peer_laws.py",),
    "nacjax/plants/step.py": (
        "tests/test_pendulum_ode.py tests/test_plant_mjx.py::test_pendulum_matches_mujoco_c",
        "tests/test_plant_mjx.py tests/test_drive.py",
    ),
    "nacjax/plants/drive.py": (
        "tests/test_drive.py -k 'pendulum or checked'",
        "tests/test_drive.py",
    ),
    "nacjax/acceleration.py": ("tests/test_online.py -k spline", _ONLINE),
    "nacjax/loops/buffer.py": ("tests/test_online.py -k 'buffer or spline'", _ONLINE),
    "nacjax/loops/slow_update.py": (
        "tests/test_control_references.py tests/test_online.py"
        " -k 'slow_update or prox or rejected'",
        _ONLINE,
    ),
    "nacjax/loops/slow.py": (
        "tests/test_metrics.py tests/test_online.py::test_updates_happen_on_schedule_and_leave_a_untouched"
        " tests/test_online.py::test_a_batch_logs_each_rollout_in_its_own_row"
        " tests/test_online.py::test_the_update_sees_the_buffer_spacing_of_its_stride",
        _ONLINE,
    ),
}
MODULES = tuple(TESTS)

OPERATORS = (
    "core/ReplaceBinaryOperator_Add_Sub",
    "core/ReplaceBinaryOperator_Sub_Add",
    "core/ReplaceBinaryOperator_Mul_Div",
    "core/ReplaceBinaryOperator_Div_Mul",
    "core/ReplaceBinaryOperator_Pow_Mul",
    "core/ReplaceBinaryOperator_Mod_FloorDiv",
    "core/ReplaceBinaryOperator_FloorDiv_Div",
    "core/ReplaceBinaryOperator_BitOr_BitAnd",
    "core/ReplaceBinaryOperator_BitAnd_BitOr",
    "core/ReplaceComparisonOperator_Lt_GtE",
    "core/ReplaceComparisonOperator_LtE_Gt",
    "core/ReplaceComparisonOperator_Gt_LtE",
    "core/ReplaceComparisonOperator_GtE_Lt",
    "core/ReplaceComparisonOperator_Eq_NotEq",
    "core/ReplaceComparisonOperator_NotEq_Eq",
    "core/ReplaceUnaryOperator_USub_UAdd",
    "core/AddNot",
    "core/ReplaceTrueWithFalse",
    "core/ReplaceFalseWithTrue",
    "core/ReplaceAndWithOr",
    "core/ReplaceOrWithAnd",
    "core/NumberReplacer",
    "core/ZeroIterationForLoop",
)

# validation, defaults and printing: not what "a wrong controller" means
SKIP_DEFINITIONS = {
    "__post_init__",
    "check_gain_matrix",
    "register_law",
    "check_law_gains",
    "adaptation_gains",
    "adaptive_gains",
    "paper_gains",
    "pd_gains",
    "make_controller",
    "slow_update_gains",
    "slow_schedule",
    "SlowUpdateConfig",
    "SlowConfig",
    "Controller",
    "check_dt",
    "check_switching",
    "buffer_init",
    "_report_progress",
    "_check_vector",
    "_vector",
    "spline_acceleration",  # the offline (scipy) splines: training data, not the loop
    "finite_difference_acceleration",
    "acceleration",
    "drive",
    "ideal_drive",
    "drive_from_json",
    "drive_as_dict",
    "py",
    None,  # module level: constants and imports
}


def _pytest_cmd(tests: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "pytest",
        "-o",
        "addopts=",  # one process per mutant: not the suite's worker processes
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        *shlex.split(tests),
    ]


# ---- generate -------------------------------------------------------------------------


def generate(out: Path) -> Path:
    from cosmic_ray.mutating import mutate_code
    from cosmic_ray.plugins import get_operator

    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp())
    cfg = work / "cr.toml"
    cfg.write_text(
        "[cosmic-ray]\n"
        f"module-path = {json.dumps([str(ROOT / m) for m in MODULES])}\n"
        'timeout = 600.0\nexcluded-modules = []\ntest-command = "true"\n'
        '[cosmic-ray.distributor]\nname = "local"\n'
    )
    session = work / "session.sqlite"
    cr = [sys.executable, "-m", "cosmic_ray.cli"]
    subprocess.run([*cr, "init", str(cfg), str(session)], check=True)
    dump = subprocess.run([*cr, "dump", str(session)], check=True, capture_output=True, text=True)
    mutants = []
    for line in dump.stdout.splitlines():
        job, _ = json.loads(line)
        (m,) = job["mutations"]
        if m["operator_name"] not in OPERATORS or m["definition_name"] in SKIP_DEFINITIONS:
            continue
        path = Path(m["module_path"])
        module = path.relative_to(ROOT).as_posix()
        code = path.read_text()
        op = get_operator(m["operator_name"])(**m["operator_args"])
        mutated = mutate_code(code, op, m["occurrence"])
        if mutated is None or mutated == code:
            continue
        diff = "".join(
            difflib.unified_diff(
                code.splitlines(True), mutated.splitlines(True), module, module, n=0
            )
        )
        mutants.append(
            {
                "module": module,
                "operator": m["operator_name"],
                "occurrence": m["occurrence"],
                "line": m["start_pos"][0],
                "definition": m["definition_name"],
                "diff": diff,
                "source": mutated,
            }
        )
    mutants.sort(key=lambda x: (x["module"], x["line"], x["operator"], x["occurrence"]))
    for i, m in enumerate(mutants):
        m["id"] = i
    path = out / "mutants.json"
    path.write_text(json.dumps(mutants))
    shutil.rmtree(work, ignore_errors=True)
    print(f"{len(mutants)} mutants over {len(MODULES)} modules -> {path}")
    return path


# ---- run ------------------------------------------------------------------------------


def _copy_tree(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".git", ".venv", ".whl", "results", "__pycache__", "*.egg-info")
    shutil.copytree(ROOT, dst, ignore=ignore, dirs_exist_ok=True)


def _env(copy: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(x for x in (str(copy), env.get("PYTHONPATH")) if x)
    env.setdefault("JAX_PLATFORMS", "cpu")
    return env


def _run_tests(copy: Path, stages: tuple[str, ...], timeout: float):
    """Run the stages in order until one fails; ``timeout`` is for all of them."""
    t0 = time.perf_counter()
    outcome, tail = "survived", ""
    for tests in stages:
        left = timeout - (time.perf_counter() - t0)
        try:
            p = subprocess.run(
                _pytest_cmd(tests),
                cwd=copy,
                env=_env(copy),
                capture_output=True,
                text=True,
                timeout=max(1.0, left),
            )
        except subprocess.TimeoutExpired:
            return "timeout", time.perf_counter() - t0, ""
        tail = (p.stdout + p.stderr)[-600:]
        if p.returncode != 0:
            outcome = "killed"
            break
    return outcome, time.perf_counter() - t0, tail


def _worker(slot: int, mutants: list, timeout: float, copies: Path, log: Path) -> None:
    copy = copies / f"w{slot}"
    with log.open("a") as f:
        for m in mutants:
            target = copy / m["module"]
            original = target.read_text()
            target.write_text(m["source"])
            try:
                outcome, secs, tail = _run_tests(copy, TESTS[m["module"]], timeout)
            finally:
                target.write_text(original)
            rec = {"id": m["id"], "outcome": outcome, "seconds": round(secs, 1), "tail": tail}
            f.write(json.dumps(rec) + "\n")
            f.flush()
            print(
                f"[w{slot}] #{m['id']} {m['module']}:{m['line']} {m['operator']} -> {outcome} "
                f"({secs:.0f} s)",
                flush=True,
            )


def run(
    mutants_path: Path,
    out: Path,
    workers: int,
    timeout: float,
    limit_s: float,
    shard: str,
    modules=(),
    skip=(),
) -> dict:
    """Run every mutant of ``shard`` (``i/k``: every k-th from the i-th) with each worker
    in its own copy; stop ``limit_s`` after the start (0: no limit) and report what
    finished, the rest as ``not run``."""
    import multiprocessing as mp

    start = time.perf_counter()
    mutants = json.loads(mutants_path.read_text())
    i, k = (int(x) for x in shard.split("/"))
    mutants = [m for m in mutants if not modules or m["module"].startswith(tuple(modules))]
    done = {
        _key(m)
        for r in skip
        for m in json.loads(Path(r).read_text())["mutants"]
        if m["outcome"] in ("killed", "survived")
    }
    mutants = [m for m in mutants if _key(m) not in done][i::k]
    out.mkdir(parents=True, exist_ok=True)
    copies = Path(tempfile.mkdtemp(prefix="mutation-"))
    for slot in range(workers):
        _copy_tree(copies / f"w{slot}")
    # the un-mutated tree passes every test command; each command runs in its own
    # copy at once, and the compilation caches are then shared by every copy
    commands = sorted({TESTS[m["module"]] for m in mutants})
    with cf.ThreadPoolExecutor(len(commands)) as pool:
        runs = dict(
            zip(
                commands,
                pool.map(
                    lambda ic: _run_tests(copies / f"w{ic[0] % workers}", ic[1], timeout * 3),
                    enumerate(commands),
                ),
                strict=True,
            )
        )
    clean = {" | ".join(c): {"outcome": o, "seconds": round(t, 1)} for c, (o, t, _) in runs.items()}
    for c, (o, _, tail) in runs.items():
        if o != "survived":
            raise SystemExit(f"the un-mutated tree fails `{c}`:\n{tail}")
    caches = [copies / f"w{i}" / ".jax_cache" for i in range(workers)]
    for src in caches:
        for dst in caches:
            if src.exists() and src != dst:
                shutil.copytree(src, dst, dirs_exist_ok=True)
    # longest test commands first, spread round-robin over the workers
    order = sorted(mutants, key=lambda m: -clean[" | ".join(TESTS[m["module"]])]["seconds"])
    shards = [order[i::workers] for i in range(workers)]
    log = out / "progress.jsonl"
    log.unlink(missing_ok=True)
    t0 = time.perf_counter()
    procs = [
        mp.get_context("spawn").Process(target=_worker, args=(i, s, timeout, copies, log))
        for i, s in enumerate(shards)
    ]
    for p in procs:
        p.start()
    for p in procs:
        left = None if limit_s <= 0 else max(0.0, limit_s - (time.perf_counter() - start))
        p.join(left)
    for p in procs:
        if p.is_alive():
            p.kill()
    wall = time.perf_counter() - t0
    by_id = {}
    if log.exists():
        for line in log.read_text().splitlines():
            rec = json.loads(line)
            by_id[rec["id"]] = rec
    for m in mutants:
        m.update(by_id.get(m["id"], {"outcome": "not run"}))
        m.pop("source", None)
    report = {
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.node()} ({os.cpu_count()} cores)",
        "command": "python scripts/mutation.py " + " ".join(sys.argv[1:]),
        "shard": shard,
        "workers": workers,
        "wall_s": round(wall, 1),
        "clean_runs": clean,
        "operators": list(OPERATORS),
        "skipped_definitions": sorted(d for d in SKIP_DEFINITIONS if d),
        "mutants": mutants,
    }
    (out / "mutation.json").write_text(json.dumps(report, indent=1))
    (out / "mutation.md").write_text(markdown(report))
    shutil.rmtree(copies, ignore_errors=True)
    print(markdown(report))
    return report


def _key(m: dict) -> tuple:
    """A mutant's identity across runs: ids change when modules are added."""
    return (m["module"], m["line"], m["operator"], m["occurrence"])


def merge(reports: list[Path], out: Path) -> dict:
    """One report from several runs (shards, resumed runs): per mutant the latest
    decided outcome (killed, survived) wins over a timeout or ``not run``."""
    runs = [json.loads(Path(r).read_text()) for r in reports]
    by_key: dict = {}
    for r in runs:
        for m in r["mutants"]:
            old = by_key.get(_key(m))
            if (
                old is None
                or m["outcome"] in ("killed", "survived")
                or (m["outcome"] == "timeout" and old["outcome"] == "not run")
            ):
                by_key[_key(m)] = m
    mutants = sorted(by_key.values(), key=_key)
    report = {
        "date": max(r["date"] for r in runs),
        "machine": "; ".join(sorted({r["machine"] for r in runs})),
        "command": "; ".join(r["command"] for r in runs),
        "workers": "; ".join(str(r["workers"]) for r in runs),
        "wall_s": "; ".join(str(r["wall_s"]) for r in runs),
        "merged_from": [str(x) for x in reports],
        "operators": runs[-1]["operators"],
        "skipped_definitions": runs[-1]["skipped_definitions"],
        "mutants": mutants,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "mutation.json").write_text(json.dumps(report, indent=1))
    (out / "mutation.md").write_text(markdown(report))
    print(markdown(report))
    return report


def markdown(report: dict) -> str:
    mutants = report["mutants"]
    lines = [
        f"# Mutation testing, {report['date']}",
        "",
        f"Machine: {report['machine']}, {report['workers']} workers, {report['wall_s']} s. "
        f"Command: `{report['command']}`.",
        "",
        "| module | mutants | killed | timeout | survived | kill rate |",
        "|---|---|---|---|---|---|",
    ]
    for module in sorted({m["module"] for m in mutants}):
        ms = [m for m in mutants if m["module"] == module]
        k = sum(m["outcome"] == "killed" for m in ms)
        t = sum(m["outcome"] == "timeout" for m in ms)
        s = sum(m["outcome"] == "survived" for m in ms)
        lines.append(
            f"| `{module}` | {len(ms)} | {k} | {t} | {s} | {(k + t) / max(1, k + t + s):.1%} |"
        )
    k = sum(m["outcome"] in ("killed", "timeout") for m in mutants)
    s = sum(m["outcome"] == "survived" for m in mutants)
    lines += ["", f"**All: {k} of {k + s} killed ({k / max(1, k + s):.1%}).**", ""]
    left = sum(m["outcome"] == "not run" for m in mutants)
    if left:
        lines += [f"{left} mutants not run (time limit).", ""]
    surv = [m for m in mutants if m["outcome"] == "survived"]
    if surv:
        lines += ["## Survivors", ""]
        for m in surv:
            body = "\n".join(
                x
                for x in m["diff"].splitlines()
                if x.startswith(("-", "+")) and not x.startswith(("---", "+++"))
            )
            note = m.get("note", "")
            lines += [
                f"- #{m['id']} `{m['module']}:{m['line']}` ({m['definition']}, {m['operator']}){' — ' + note if note else ''}",
                "```diff",
                body,
                "```",
            ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate")
    g.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("run")
    r.add_argument("--mutants", type=Path, required=True)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2) - 1))
    r.add_argument("--timeout", type=float, default=240.0, help="per mutant, s")
    r.add_argument(
        "--limit", type=float, default=0.0, help="stop after this many s in all (0: none)"
    )
    r.add_argument("--shard", default="0/1", help="i/k: run every k-th mutant from the i-th")
    r.add_argument("--modules", nargs="*", default=(), help="only mutants of these paths")
    r.add_argument(
        "--skip",
        nargs="*",
        default=(),
        type=Path,
        help="reports (mutation.json) whose killed or surviving mutants are not run again",
    )
    mg = sub.add_parser("merge")
    mg.add_argument("reports", nargs="+", type=Path)
    mg.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    if a.cmd == "generate":
        generate(a.out)
    elif a.cmd == "merge":
        merge(a.reports, a.out)
    else:
        run(a.mutants, a.out, a.workers, a.timeout, a.limit, a.shard, a.modules, a.skip)


if __name__ == "__main__":
    main()
