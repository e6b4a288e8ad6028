"""Forward against reverse mode for ``nacjax tune``'s gradient: compile and run time of
one gradient of the closed-loop metric, on one scenario, in one process.

    python studies/tuning/tune_modes.py --scenario pendulum-friction --params lam ks P \\
        --set duration_s=4 --train 4 --out studies/tuning/records/DATE-DEVICE-tune-modes.json

Each mode: the first call (compilation and one run) and the median of ``--repeats``
further calls (``block_until_ready``); the two gradients' largest relative difference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import _xla
from nacjax import experiments as ex
from nacjax.scenario.program import batch_inputs
from nacjax.storage import machine
from nacjax.tuning import (
    closed_loop_loss,
    differentiable,
    param_space,
    trajectories,
    value_and_grad,
)
from nacjax.tuning.tune import resolve_params


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="pendulum-friction")
    ap.add_argument("--params", nargs="+", default=["lam", "ks", "P"])
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--train", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    config = differentiable(ex.get_config(args.scenario, ex.parse_set(args.set)))
    paths = resolve_params(config, args.params)
    inputs, schedule = batch_inputs(trajectories(config, range(1, args.train + 1)))
    one = jax.tree_util.tree_map(lambda x: x[0], (inputs, schedule))
    space = param_space(paths, *one)
    z = space.read(*one)
    rows, grads = {}, {}
    for mode in ("forward", "reverse"):
        _, loss = closed_loop_loss(config, space, mode)
        f = _xla.jit(value_and_grad(loss, mode))
        t0 = time.perf_counter()
        (value, _), grad = jax.block_until_ready(f(z, inputs, schedule))
        first = time.perf_counter() - t0
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(f(z, inputs, schedule))
            times.append(time.perf_counter() - t0)
        grads[mode] = np.asarray(grad)
        rows[mode] = {
            "first_call_s": first,
            "median_s": float(np.median(times)),
            "loss": float(value),
        }
        print(mode, rows[mode], flush=True)
    diff = np.max(
        np.abs(grads["forward"] - grads["reverse"]) / np.maximum(np.abs(grads["forward"]), 1e-12)
    )
    result = {
        "command": "python studies/tuning/tune_modes.py " + " ".join(argv or sys.argv[1:]),
        "scenario": args.scenario,
        "params": paths,
        "numbers_tuned": space.size,
        "trajectories": args.train,
        "overrides": args.set,
        "modes": rows,
        "gradient_max_rel_difference": float(diff),
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "jax": jax.__version__,
        "date": time.strftime("%Y-%m-%d"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
