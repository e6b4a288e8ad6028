"""What one control step costs in a real-time loop, the C++ step (``native``) and the
jitted JAX step (``xla``, :class:`~nacjax.controllers.RealtimeStep`) in the same run:
back to back, after a sleep of one control period, and after spinning through it, for
a scenario's controller, in one process.

    python benchmarks/realtime_step.py --out benchmarks/results
    python benchmarks/realtime_step.py --model assets/servo_arm.xml --network servo-arm \\
        --period 0.001 --xla-threads 1 --name servo-arm-1khz-1thread
    python benchmarks/realtime_step.py --wake-seconds 60 --period 0.001 --name wake-1khz

``--wake-seconds``: no step at all, the machine's own floor: a bare loop sleeping to
each deadline on the loop's core and one on the robot's, side by side, placed as
``nacjax realtime`` places them (:mod:`nacjax.realtime.scheduling`: the core, memory
locked, ``SCHED_FIFO``), then the same storing one log-sized row a tick into memory
allocated before, then under the default scheduler; how late each wakes.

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
    ap.add_argument("--steps", nargs="+", choices=("native", "xla"), default=["native", "xla"])
    ap.add_argument("--name", default="realtime_step", help="the record's name")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    ap.add_argument("--wake-seconds", type=float, help="only the bare loops, this long")
    args = ap.parse_args(argv)
    if args.wake_seconds:
        return _wake(args, argv)
    if args.xla_threads == 1:  # before JAX starts its CPU backend
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {SINGLE_THREAD}".strip()
    from nacjax.bench.timing import result_header, write_result
    from nacjax.experiments import get_config
    from nacjax.realtime import ControlLoop

    sets = {"run.duration_s": 10.0, "run.control_hz": 1.0 / args.period}
    config = get_config(args.scenario, sets, model=args.model, network=args.network)
    result = {**result_header("benchmarks/realtime_step.py", argv), "cases": {}}
    result["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    ms = f"{args.period * 1e3:g} ms"
    commands = {}
    for backend in args.steps:
        loop = ControlLoop(config, step=backend)
        rt, (rq, rqd, rqdd) = loop.step, loop.refs
        q = np.zeros(loop.n, np.float32)
        for name, wait in (
            ("back to back", None),
            (f"after {ms} asleep", time.sleep),
            (f"after {ms} spinning", _spin),
        ):
            times, out = [], []
            for k in range(min(args.ticks, len(rq))):
                if wait is not None:
                    wait(args.period)
                t = time.perf_counter()
                out.append(np.asarray(rt(q, q, rq[k], rqd[k], rqdd[k], adapt=True)))
                times.append(time.perf_counter() - t)
            commands.setdefault(backend, out)
            us = 1e6 * np.asarray(times[5:])
            case = f"{rt.backend}, {name}"
            result["cases"][case] = {
                "median_us": float(np.median(us)),
                "p99_us": float(np.percentile(us, 99)),
                "max_us": float(us.max()),
            }
            print(case, result["cases"][case], flush=True)
    if len(commands) == 2:  # the two steps' commands over the first case's ticks
        a, b = (np.asarray(x) for x in commands.values())
        result["largest_command_difference"] = float(np.abs(a - b).max())
    md = [
        f"# The control step in a loop, {result['device']}, {result['date']}",
        "",
        f"`{result['command']}` (XLA_FLAGS `{result['xla_flags']}`)",
        "",
    ]
    md += ["| case | median µs | p99 µs | max µs |", "|---|---|---|---|"]
    md += [
        f"| {n} | {c['median_us']:.0f} | {c['p99_us']:.0f} | {c['max_us']:.0f} |"
        for n, c in result["cases"].items()
    ]
    if "largest_command_difference" in result:
        md += [
            "",
            f"Largest difference between the two steps' commands: "
            f"{result['largest_command_difference']:.1e} rad.",
        ]
    write_result(args.out, args.name, result, "\n".join(md) + "\n")
    return 0


def _bare_loop(role: str, priority: int, rows: bool, period: float, seconds: float, conn):
    from nacjax.realtime import scheduling

    n = int(seconds / period)
    late = np.empty(n)
    table = np.zeros((n, 48)) if rows else None  # a log's row a tick, in memory
    placed = scheduling.place(role, priority)
    refused = [x for x in (placed.refused, priority and scheduling.lock_memory()) if x]
    conn.recv()  # both loops start together
    t0 = time.monotonic() + 0.05
    for k in range(n):
        deadline = t0 + k * period
        left = deadline - time.monotonic()
        if left > 0:
            time.sleep(left)
        late[k] = time.monotonic() - deadline
        if rows:
            table[k] = k
    conn.send((late, refused))


def _wake(args, argv) -> int:
    import multiprocessing as mp

    from nacjax.bench.timing import result_header, write_result
    from nacjax.realtime import scheduling

    result = {**result_header("benchmarks/realtime_step.py", argv), "cases": {}}
    ctx = mp.get_context("spawn")
    for priority, rows in ((scheduling.PRIORITY, False), (scheduling.PRIORITY, True), (0, False)):
        pipes, procs = [], []
        for role in ("loop", "robot"):
            parent, child = ctx.Pipe()
            loop_args = (role, priority, rows, args.period, args.wake_seconds, child)
            p = ctx.Process(target=_bare_loop, args=loop_args)
            p.start()
            pipes.append((role, parent))
            procs.append(p)
        time.sleep(1.0)
        for _, parent in pipes:
            parent.send("go")
        for role, parent in pipes:
            late, refused = parent.recv()
            ms = 1e3 * late
            case = f"{role}'s core, {f'SCHED_FIFO {priority}' if priority else 'default'}"
            case += ", a row stored a tick" if rows else ""
            result["cases"][case] = {
                "p50_ms": float(np.median(ms)),
                "p99_ms": float(np.percentile(ms, 99)),
                "max_ms": float(ms.max()),
                "over_half_period": int(np.sum(late > 0.5 * args.period)),
                "over_0.8_period": int(np.sum(late > 0.8 * args.period)),
                "refused": refused,
            }
            print(case, result["cases"][case], flush=True)
        for p in procs:
            p.join()
    md = [
        f"# Bare loops waking at each deadline, {result['device']}, {result['date']}",
        "",
        f"`{result['command']}`: {args.wake_seconds:g} s at {args.period * 1e3:g} ms",
        "",
        "| loop | p50 ms | p99 ms | max ms | > ½ period | > 0.8 period |",
        "|---|---|---|---|---|---|",
    ]
    md += [
        f"| {n}{' (refused: ' + '; '.join(c['refused']) + ')' if c['refused'] else ''} | "
        f"{c['p50_ms']:.3f} | {c['p99_ms']:.3f} | {c['max_ms']:.2f} | "
        f"{c['over_half_period']} | {c['over_0.8_period']} |"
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
