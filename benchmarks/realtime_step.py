"""What one ``RealtimeStep`` call costs in a real-time loop: back to back, after a sleep
of one control period, and after spinning through it, for a scenario's controller, in
one process.

    python benchmarks/realtime_step.py --out benchmarks/results
    python benchmarks/realtime_step.py --model assets/servo_arm.xml --network servo-arm \\
        --period 0.001 --xla-threads 1 --name servo-arm-1khz-1thread

Each case: ``--ticks`` calls (reference of each tick, the measurement zero), the median,
p99 and max of the call (``block_until_ready`` through ``np.asarray``). ``--xla-threads
1`` runs XLA:CPU on the calling thread alone (no intra-op thread pool to wake).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

SINGLE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--period", type=float, default=0.01, help="control period, s")
    ap.add_argument("--scenario", default="baxter-exp2")
    ap.add_argument("--model", help="an MJCF of one's own")
    ap.add_argument("--network", help="its network (with --model)")
    ap.add_argument("--xla-threads", type=int, choices=(0, 1), default=0, help="1: one thread")
    ap.add_argument("--name", default="realtime_step", help="the record's name")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    if args.xla_threads == 1:  # before JAX starts its CPU backend
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {SINGLE_THREAD}".strip()
    from nacjax.bench.timing import result_header, write_result
    from nacjax.experiments import get_config
    from nacjax.realtime import ControlLoop

    sets = {"run.duration_s": 10.0, "run.control_hz": 1.0 / args.period}
    config = get_config(args.scenario, sets, model=args.model, network=args.network)
    loop = ControlLoop(config)
    rt, (rq, rqd, rqdd) = loop.step, loop.refs
    q = np.zeros(loop.n, np.float32)
    result = {**result_header("benchmarks/realtime_step.py", argv), "cases": {}}
    result["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    ms = f"{args.period * 1e3:g} ms"
    for name, wait in (
        ("back to back", None),
        (f"after {ms} asleep", time.sleep),
        (f"after {ms} spinning", _spin),
    ):
        times = []
        for k in range(min(args.ticks, len(rq))):
            if wait is not None:
                wait(args.period)
            t = time.perf_counter()
            np.asarray(rt(q, q, rq[k], rqd[k], rqdd[k], adapt=True))
            times.append(time.perf_counter() - t)
        us = 1e6 * np.asarray(times[5:])
        result["cases"][name] = {
            "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()),
        }
        print(name, result["cases"][name], flush=True)
    md = [
        f"# RealtimeStep in a loop, {result['device']}, {result['date']}",
        "",
        f"`{result['command']}` (XLA_FLAGS `{result['xla_flags']}`)",
        "",
    ]
    md += ["| case | median µs | p99 µs | max µs |", "|---|---|---|---|"]
    md += [
        f"| {n} | {c['median_us']:.0f} | {c['p99_us']:.0f} | {c['max_us']:.0f} |"
        for n, c in result["cases"].items()
    ]
    write_result(args.out, args.name, result, "\n".join(md) + "\n")
    return 0


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


if __name__ == "__main__":
    raise SystemExit(main())
