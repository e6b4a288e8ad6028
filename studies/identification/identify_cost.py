"""Where the time of ``nacjax identify`` goes on Baxter with the calibrated drive: making
the log, the first and a later evaluation of the segments, tracing and lowering one
Levenberg–Marquardt step, compiling it, and running it, for a short log.

    python studies/identification/identify_cost.py --params payload_kg --seconds 1 \\
        --out studies/identification/records/DATE-DEVICE-identify-cost.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, plants
from nacjax.identification import (
    evaluate,
    lm_init,
    lm_step,
    problem,
    record_log,
    segments,
)
from nacjax.storage import machine
from nacjax.training.excitation import SinusoidExcitation, sinusoid_commands


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", nargs="+", default=["payload_kg"])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--segment-ticks", type=int, default=20)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    times = {}

    def clock(name, f):
        t0 = time.perf_counter()
        out = f()
        times[name] = time.perf_counter() - t0
        print(f"{name}: {times[name]:.2f} s", flush=True)
        return out

    p = plants.baxter(drive="rethink")
    truth = plants.nominal(
        p, payload_mass=0.5, payload_time=0.0, noise_std_q=1e-3, noise_std_qd=1e-2
    )
    n = int(round(args.seconds / p.control_dt)) + 1
    excitation = SinusoidExcitation(n_traj=1, n_samples=n, seed=5)
    cmd = sinusoid_commands(np.asarray(p.joint_range), p.control_dt, excitation)[0]
    log = clock("record_log", lambda: record_log(p, truth, cmd))
    pr = problem(p, args.params, has_qd=True)
    segs = segments(log, args.segment_ticks)
    run = _xla.jit(lambda u, dx, s: evaluate(pr, u, dx, s))
    u0, dx0 = jnp.asarray(pr.u0), jnp.zeros((segs.q0.shape[0], 2 * p.n_joints))
    cost = clock("evaluate_first", lambda: jax.block_until_ready(run(u0, dx0, segs)[0]))
    clock("evaluate_again", lambda: jax.block_until_ready(run(u0, dx0, segs)[0]))
    step = _xla.jit(lambda st, s: lm_step(pr, s, st))
    st = lm_init(pr, segs, cost)
    lowered = clock("step_trace_and_lower", lambda: step.lower(st, segs))
    compiled = clock("step_compile", lowered.compile)
    clock("step_run", lambda: jax.block_until_ready(compiled(st, segs)))
    clock("step_run_again", lambda: jax.block_until_ready(compiled(st, segs)))
    record = {
        "command": "python studies/identification/identify_cost.py "
        + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(),
        "device": str(jax.devices()[0].device_kind),
        "jax": jax.__version__,
        "params": args.params,
        "numbers_fitted": int(pr.u0.size),
        "segments": int(segs.q0.shape[0]),
        "segment_ticks": args.segment_ticks,
        "tangents_per_segment": int(pr.u0.size + 2 * p.n_joints),
        "seconds": times,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
