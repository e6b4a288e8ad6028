"""What limits tuning baxter-exp2 over P, the slow update's learning rate and prox.

``nacjax tune`` is asked to lower baxter-exp2's held-out error 3.5x over P, the slow
update's learning rate and prox. This measures how far any choice of those three can
go, and what moves the error instead, on the tuning runs' own metric and trajectories
(the Frobenius norm of the tracking error, the training and held-out seeds of
``nacjax tune``, MJX physics):

* ``grid``: a wide product grid of factors on the three fields (``--factors-P``,
  ``--factors-lr``, ``--factors-prox``), every point on the training trajectories,
  the best one then on the held-out ones: an upper bound on what a tuner over these
  fields can reach inside the grid's box;
* ``gains``: the velocity gains ``Λ`` and ``K_s`` (and ``P``) of a tuned exp1 run
  (``--gains tuned.json``), with the scenario's learning rate and prox, and the same
  gains over the P factors: the error that the three fields leave to the gains;
* each of those points again with the slow updates off (``first_update_s = inf``):
  what the updates themselves add; and P alone over ``--factors-P-off`` with the
  updates off (where a vanishing learning rate leads).

    python studies/tuning/tune_exp2_bounds.py --set duration_s=20 ... \\
        --gains studies/tuning/records/2026-12-18-cpu-2core-tune-exp1-15/tuned.json \\
        --out studies/tuning/records/DATE-DEVICE-tune-exp2-bounds.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla
from nacjax import experiments as ex
from nacjax.scenario.program import batch_inputs
from nacjax.storage import machine
from nacjax.tuning.loss import closed_loop_loss, differentiable
from nacjax.tuning.params import param_space
from nacjax.tuning.tune import HELDOUT_SEED, trajectories

PATHS = ["controller.lam", "controller.ks", "law.P", "update.learning_rate", "update.prox"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="baxter-exp2")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--factors-P", type=float, nargs="+", default=[0.01, 0.03, 0.1, 0.3, 1.0])
    ap.add_argument("--factors-lr", type=float, nargs="+", default=[0.1, 1.0, 10.0])
    ap.add_argument("--factors-prox", type=float, nargs="+", default=[0.1, 1.0, 10.0])
    ap.add_argument(
        "--factors-P-off",
        type=float,
        nargs="*",
        default=[0.3, 1.0, 3.0, 10.0],
        help="P factors run with the slow updates off",
    )
    ap.add_argument("--gains", type=Path, help="tuned.json of an exp1 tuning run")
    ap.add_argument("--train", type=int, default=4)
    ap.add_argument("--heldout", type=int, default=4)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    config = differentiable(ex.get_config(args.scenario, ex.parse_set(args.set)))
    train_seeds = range(1, 1 + args.train)
    held_seeds = range(HELDOUT_SEED, HELDOUT_SEED + args.heldout)
    # the same points with the slow updates off (the schedule's first update never
    # comes): what the updates themselves add to the error
    off = ex.with_overrides(config, {"first_update_s": float("inf")})
    tr_in, tr_sched = batch_inputs(trajectories(config, train_seeds))
    ho_in, ho_sched = batch_inputs(trajectories(config, held_seeds))
    train_off = batch_inputs(trajectories(off, train_seeds))
    held_off = batch_inputs(trajectories(off, held_seeds))
    one = jax.tree_util.tree_map(lambda x: x[0], (tr_in, tr_sched))
    space = param_space(PATHS, *one, bounds={p: (1e-12, 1e12) for p in PATHS})
    sizes = [int(np.prod(s)) for s in space.shapes]
    starts = np.cumsum([0, *sizes[:-1]])
    segment = {p: slice(int(o), int(o) + n) for p, o, n in zip(PATHS, starts, sizes, strict=True)}
    z0 = np.asarray(space.read(*one), np.float64)
    _, loss = closed_loop_loss(config, space, "forward")
    over_points = _xla.jit(jax.vmap(lambda z, i, s: loss(z, i, s)[0], in_axes=(0, None, None)))

    def scaled(z, path, factor):
        z = z.copy()
        z[segment[path]] += np.log(factor)
        return z

    def with_values(z, values: dict):
        z = z.copy()
        for path, v in values.items():
            z[segment[path]] = np.log(np.asarray(v, np.float64))
        return z

    def run(zs, inputs, schedule):
        out = over_points(jnp.asarray(np.stack(zs), jnp.float32), inputs, schedule)
        return [float(x) for x in np.asarray(jax.block_until_ready(out))]

    names = ["law.P", "update.learning_rate", "update.prox"]
    grid = list(itertools.product(args.factors_P, args.factors_lr, args.factors_prox))
    zs = [z0]
    for f in grid:
        z = z0
        for path, factor in zip(names, f, strict=True):
            z = scaled(z, path, factor)
        zs.append(z)
    labels = ["start"] + [f"grid P x{f[0]:g}, lr x{f[1]:g}, prox x{f[2]:g}" for f in grid]
    gains = None
    if args.gains is not None:
        gains = json.loads(args.gains.read_text())
        base = with_values(z0, {p: v for p, v in gains.items() if p in PATHS})
        zs.append(base)
        labels.append(f"{args.gains} (its {', '.join(sorted(gains))})")
        for f in args.factors_P:
            zs.append(scaled(base, "law.P", f))
            labels.append(f"{args.gains.parent.name} gains, P x{f:g} of its P")
    t0 = time.perf_counter()
    train = run(zs, tr_in, tr_sched)
    train_s = time.perf_counter() - t0
    finite = lambda xs: [x if np.isfinite(x) else np.inf for x in xs]  # noqa: E731
    best_grid = 1 + int(np.argmin(finite(train[1 : 1 + len(grid)])))
    picks = {"start": 0, "grid_best": best_grid}
    if gains is not None:
        first = 1 + len(grid)
        picks["gains"] = first
        picks["gains_best_P"] = first + int(np.argmin(finite(train[first:])))
    picked = [zs[i] for i in picks.values()]
    held = dict(zip(picks, run(picked, ho_in, ho_sched), strict=True))
    rows = {
        k: {
            "what": labels[i],
            "train": train[i],
            "heldout": held[k],
            "heldout_improvement": held["start"] / held[k],
        }
        for k, i in picks.items()
    }
    off_train = run(picked, *train_off)
    off_held = run(picked, *held_off)
    for j, (k, i) in enumerate(picks.items()):
        rows[f"{k}_updates_off"] = {
            "what": f"{labels[i]}, slow updates off",
            "train": off_train[j],
            "heldout": off_held[j],
            "heldout_improvement": held["start"] / off_held[j],
        }
    # P alone with the updates off: the limit of a vanishing learning rate
    if args.factors_P_off:
        sweep = [scaled(z0, "law.P", f) for f in args.factors_P_off]
        sweep_train = run(sweep, *train_off)
        j = int(np.argmin(finite(sweep_train)))
        sweep_held = run([sweep[j]], *held_off)[0]
        rows["updates_off_best_P"] = {
            "what": f"start, P x{args.factors_P_off[j]:g}, slow updates off",
            "train": sweep_train[j],
            "heldout": sweep_held,
            "heldout_improvement": held["start"] / sweep_held,
            "train_over_P": dict(zip(map(str, args.factors_P_off), sweep_train, strict=True)),
        }
    result = {
        "command": "python studies/tuning/tune_exp2_bounds.py " + " ".join(argv or sys.argv[1:]),
        "scenario": config.name,
        "overrides": args.set,
        "train_seeds": list(train_seeds),
        "heldout_seeds": list(held_seeds),
        "rows": rows,
        "grid": {
            "factors": {
                "law.P": args.factors_P,
                "update.learning_rate": args.factors_lr,
                "update.prox": args.factors_prox,
            },
            "points": len(grid),
            "diverged_points": int(np.sum(~np.isfinite(train[1 : 1 + len(grid)]))),
        },
        "all_train": dict(zip(labels, train, strict=True)),
        "train_call_s": train_s,
        "wall_s": time.perf_counter() - t_start,
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "jax": jax.__version__,
        "date": time.strftime("%Y-%m-%d"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
