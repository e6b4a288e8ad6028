"""baxter-exp1 with two networks, side by side: the mean ℓ2 error per joint over the
scenario's six references (seed 101 and its more_seeds 102-106; closed-loop training
draws its references from seeds 1000 on and 20000 on, so all six are held out), under
the nominal plant and under plant conditions no training rollout had (a reality gap of
another draw, a heavier payload, doubled friction with softer springs).

Each run is the command a user types, ``nacjax experiment baxter-exp1 --network N
--set ...``; its metrics.json is read back.

    python studies/closed_loop/evaluate.py --networks baxter-rethink runs/closed-loop \\
        --out studies/closed_loop/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CONDITIONS = {
    "nominal": [],
    "gap-0.2-seed-777": ["plant.gap=0.2", "plant.gap_seed=777"],
    "payload-2.0": ["plant.payload_kg=2.0", "plant.payload_s=5"],
    "friction-x2-springs-0.85": [
        "plant.friction_scale=2",
        "plant.friction_switch_s=0",
        "plant.stiffness_scale=0.85",
    ],
}


def run(network: str, condition: str, out: Path, duration_s: float | None = None, sets=()) -> dict:
    extra = ([] if duration_s is None else [f"run.duration_s={duration_s:g}"]) + list(sets)
    sets = [x for s in [*CONDITIONS[condition], *extra] for x in ("--set", s)]
    cmd = [sys.executable, "-m", "nacjax", "experiment", "baxter-exp1", "--network", network]
    cmd += [*sets, "--out", str(out), "--force"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    m = json.loads((out / "metrics.json").read_text())
    ad = [m["controllers"]["adaptive"]["l2"], *m["more_seeds"]["adaptive_l2"]]
    pd = [m["controllers"]["pd"]["l2"], *m["more_seeds"]["pd_l2"]]
    return {
        "joints": m["joints"],
        "adaptive_l2": ad,
        "pd_l2": pd,
        "mean_adaptive_l2": np.mean(ad, axis=0).tolist(),
        "mean_pd_l2": np.mean(pd, axis=0).tolist(),
        "diverged": bool(m["controllers"]["adaptive"]["diverged"]),
        "wall_s": time.perf_counter() - t0,
        "command": " ".join(cmd[1:]),
    }


def table(results: dict, names: list[str]) -> list[str]:
    joints = next(iter(results.values()))[names[0]]["joints"]
    lines = []
    for cond, by_net in results.items():
        a, b = (np.asarray(by_net[n]["mean_adaptive_l2"]) for n in names)
        pd = np.asarray(by_net[names[0]]["mean_pd_l2"])
        lines += [
            f"**{cond}**: mean adaptive ℓ2 (rad) over references 101-106",
            "",
            "| | " + " | ".join(joints) + " | mean |",
            "|---|" + "---|" * (len(joints) + 1),
            f"| PD | {' | '.join(f'{x:.3f}' for x in pd)} | {pd.mean():.3f} |",
            f"| {names[0]} | {' | '.join(f'{x:.3f}' for x in a)} | {a.mean():.3f} |",
            f"| {names[1]} | {' | '.join(f'{x:.3f}' for x in b)} | {b.mean():.3f} |",
            "| change % | "
            + " | ".join(f"{100 * (y / x - 1):+.1f}" for x, y in zip(a, b, strict=True))
            + f" | {100 * (b.mean() / a.mean() - 1):+.1f} |",
            "",
        ]
        per_ref = [
            100 * (np.mean(y) / np.mean(x) - 1)
            for x, y in zip(
                by_net[names[0]]["adaptive_l2"], by_net[names[1]]["adaptive_l2"], strict=True
            )
        ]
        lines += [
            "change of the mean over joints per reference (101-106): "
            + ", ".join(f"{c:+.1f} %" for c in per_ref),
            "",
        ]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--networks", nargs=2, required=True, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--duration-s", type=float, help="each run this long (default: the scenario's 25 s)"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="an override for every run (e.g. law.P=0.5)",
    )
    ap.add_argument(
        "--work", type=Path, help="where the experiments' folders go (default: a temporary one)"
    )
    args = ap.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="closed-loop-eval-"))
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict = {}
    for cond in args.conditions:
        results[cond] = {}
        for i, net in enumerate(args.networks):
            r = run(net, cond, work / f"{cond}-{i}", args.duration_s, args.set)
            results[cond][net] = r
            print(f"{cond} {net}: mean ℓ2 {np.mean(r['mean_adaptive_l2']):.4f} rad", flush=True)
    from nacjax.runs import provenance

    record = {**provenance(), "command": " ".join(sys.argv), "results": results}
    (args.out / "evaluate.json").write_text(json.dumps(record, indent=1))
    (args.out / "evaluate.md").write_text("\n".join(table(results, args.networks)) + "\n")
    print("\n".join(table(results, args.networks)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
