"""How much of a closed-loop result is float32 rounding? ``baxter-exp1`` (or another
non-learning scenario) run as a batch: the recorded run, then the same run with the
measurement perturbed at the level of float32 rounding (sensor noise of std
``--noise`` rad and rad/s, one seed per rollout). Each rollout's per-joint ℓ2/ℓ∞
errors and the spread over the batch are written, for PD and the adaptive controller.

A machine with other vector instructions (AVX2 against AVX-512) compiles other
XLA:CPU code, rounds differently, and moves a closed-loop result by about what this
spread shows.

    python studies/integration_accuracy/rounding_sensitivity.py --out studies/integration_accuracy/records/DATE-DEVICE-rounding
    python studies/integration_accuracy/rounding_sensitivity.py --scenario baxter-exp1-ideal --seeds 4 --out OUT
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import experiments as ex
from nacjax.metrics import per_joint_norms
from nacjax.storage import machine


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="baxter-exp1")
    ap.add_argument("--seeds", type=int, default=4, help="perturbed rollouts beside the recorded")
    ap.add_argument("--noise", type=float, default=1e-7, help="measurement perturbation std")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    base = ex.get_config(args.scenario, ex.parse_set(args.set))
    if base.learning:
        raise SystemExit(f"{args.scenario}: a scenario without online learning, please")
    configs = [base] + [
        ex.with_overrides(base, {"noise_q": args.noise, "noise_qd": args.noise, "seed": s + 1})
        for s in range(args.seeds)
    ]
    result = {}
    for kind in ("pd", "adaptive"):
        batch = [ex.with_overrides(c, {"controller": kind}) for c in configs]
        t0 = time.perf_counter()
        plant, _, logs, _ = ex.run_configs(batch)
        e = np.asarray(jax.block_until_ready(logs.e))
        t = np.asarray(logs.t[0])
        rows = [per_joint_norms(base.samples(t, e[i])[1]) for i in range(len(batch))]
        l2 = np.array([r["l2"] for r in rows])
        linf = np.array([r["linf"] for r in rows])
        result[kind] = {
            "l2": l2.tolist(),
            "linf": linf.tolist(),
            "l2_spread_percent": (100 * (l2.max(0) - l2.min(0)) / l2.mean(0)).tolist(),
            "linf_spread_percent": (100 * (linf.max(0) - linf.min(0)) / linf.mean(0)).tolist(),
            "wall_s": time.perf_counter() - t0,
        }
        print(
            f"{kind}: l2 spread % per joint "
            + " ".join(f"{x:.1f}" for x in result[kind]["l2_spread_percent"]),
            flush=True,
        )
    imp = 100 * (1 - np.array(result["adaptive"]["l2"]) / np.array(result["pd"]["l2"]))
    report = {
        "date": datetime.date.today().isoformat(),
        "command": "python studies/integration_accuracy/rounding_sensitivity.py "
        + " ".join(argv or sys.argv[1:]),
        "machine": machine(),
        "jax": jax.__version__,
        "scenario": args.scenario,
        "noise": args.noise,
        "joints": list(plant.joint_names),
        "controllers": result,
        "l2_improvement_percent": imp.tolist(),
        "mean_l2_improvement_percent": imp.mean(1).tolist(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "rounding.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [
        f"# {args.scenario}: closed-loop errors under rounding-level perturbations "
        f"({report['date']})",
        "",
        f"`{report['command']}` — {report['machine']}, jax {report['jax']}. Rollout 0 is "
        f"the recorded run; rollouts 1-{args.seeds} add measurement noise of std "
        f"{args.noise:g} (rad, rad/s), one seed each.",
        "",
        "| joint | PD ℓ2 min-max | spread % | adaptive ℓ2 min-max | spread % |",
        "|---|---|---|---|---|",
    ]
    for j, name in enumerate(report["joints"]):
        p, a = np.array(result["pd"]["l2"])[:, j], np.array(result["adaptive"]["l2"])[:, j]
        lines.append(
            f"| {name} | {p.min():.4f}-{p.max():.4f} | {result['pd']['l2_spread_percent'][j]:.1f}"
            f" | {a.min():.4f}-{a.max():.4f} | {result['adaptive']['l2_spread_percent'][j]:.1f} |"
        )
    m = report["mean_l2_improvement_percent"]
    lines += [
        "",
        "Mean ℓ2 improvement over PD per rollout (%): " + ", ".join(f"{x:.1f}" for x in m),
    ]
    (args.out / "rounding.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
