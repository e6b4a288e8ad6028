"""What one ``RealtimeStep`` call costs in a real-time loop: back to back against after a
sleep of one control period, for baxter-exp2's controller, in one process.

    python benchmarks/realtime_step.py --out benchmarks/results

Each case: ``--ticks`` calls (reference of each tick, the measurement zero), the median,
p99 and max of the call (``block_until_ready`` through ``np.asarray``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from nacjax.bench.timing import result_header, write_result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=500)
    ap.add_argument("--period", type=float, default=0.01, help="sleep between calls, s")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    from nacjax.experiments import get_config
    from nacjax.realtime import ControlLoop

    loop = ControlLoop(get_config("baxter-exp2", {"run.duration_s": 10.0}))
    rt, (rq, rqd, rqdd) = loop.step, loop.refs
    q = np.zeros(loop.n, np.float32)
    result = {**result_header("benchmarks/realtime_step.py", argv), "cases": {}}
    for name, sleep in (
        ("back to back", 0.0),
        (f"after {args.period * 1e3:g} ms asleep", args.period),
    ):
        times = []
        for k in range(args.ticks):
            if sleep:
                time.sleep(sleep)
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
        f"`{result['command']}`",
        "",
    ]
    md += ["| case | median µs | p99 µs | max µs |", "|---|---|---|---|"]
    md += [
        f"| {n} | {c['median_us']:.0f} | {c['p99_us']:.0f} | {c['max_us']:.0f} |"
        for n, c in result["cases"].items()
    ]
    write_result(args.out, "realtime_step", result, "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
