"""Benchmark: the closed loop with MJX physics against MuJoCo C physics, side by side.

The bench workload (baxter-exp2-ideal, events x1/5 or with ``--quick`` x1/25) for
each controller kind asked for (``pd``: no network; ``adaptive``: network and law,
no slow updates; ``learning``: with the slow updates) at each batch, once per
physics path (``run.physics``). Compile apart; the runs of the two paths alternate
(``--repeats`` rounds), so machine drift hits both alike; medians.

    python studies/cpu_programs/physics_paths.py --quick --kinds pd adaptive --batches 1 16 \
        --out studies/cpu_programs/records/DATE-cpu-2core-physics_paths.json

With ``--scenario NAME`` the workload is that scenario as configured (``--duration``
seconds; e.g. ``baxter-exp1``, the calibrated arm with its drive) instead of the
bench's kinds.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import jax
import numpy as np

from nacjax.bench.timing import result_header
from nacjax.bench.workloads import QUICK_EXP2, SHORT_EXP2, workload_config
from nacjax.experiments import get_config, program
from nacjax.scenario.program import batch_inputs

PATHS = ("mjx", "c")


def _prepare(kind, batch, physics, work, scenario=None):
    if scenario:
        cfg = get_config(scenario, {**work, "run.physics": physics})
    else:
        cfg = workload_config(kind, {**work, "run.physics": physics})
    plant, _, fn = program(cfg, log="blocks" if cfg.slow_loop else "full")
    inputs, schedule = batch_inputs([cfg] * batch)
    t0 = time.perf_counter()
    jax.block_until_ready(fn(inputs, schedule))
    first = time.perf_counter() - t0
    return cfg, plant, lambda: jax.block_until_ready(fn(inputs, schedule)), first


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", nargs="+", default=["pd", "adaptive"])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="5 s rollouts (else 25 s)")
    ap.add_argument("--scenario", help="this scenario as configured instead of the kinds")
    ap.add_argument("--duration", type=float, default=20.0, help="with --scenario, seconds")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    work = QUICK_EXP2 if args.quick else SHORT_EXP2
    kinds = args.kinds
    if args.scenario:
        work, kinds = {"duration_s": args.duration}, [args.scenario]
    rows = []
    for kind in kinds:
        for batch in args.batches:
            prepared = {p: _prepare(kind, batch, p, work, args.scenario) for p in PATHS}
            runs = {p: [] for p in PATHS}
            for _ in range(args.repeats):
                for p in PATHS:
                    t0 = time.perf_counter()
                    prepared[p][2]()
                    runs[p].append(time.perf_counter() - t0)
            for p in PATHS:
                cfg, plant, _, first = prepared[p]
                run_s = float(np.median(runs[p]))
                steps = batch * cfg.n_ticks * plant.n_substeps
                row = {
                    "kind": kind,
                    "batch": batch,
                    "physics": plant.physics,
                    "first_call_s": first,
                    "run_s": run_s,
                    "runs_s": runs[p],
                    "env_steps_per_s": steps / run_s,
                }
                rows.append(row)
                print(json.dumps(row), flush=True)
            mjx, c = (float(np.median(runs[p])) for p in PATHS)
            print(f"{kind} @{batch}: c runs in {c / mjx:.2f}x the time of mjx", flush=True)
    out = {
        **result_header("studies/cpu_programs/physics_paths.py", argv),
        "cpu_count": os.cpu_count(),
        "workload": {"scenario": args.scenario or "baxter-exp2-ideal", "overrides": work},
        "note": "first_call_s: trace, compile and one run; run_s: median of the alternating runs",
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
