"""``nacjax tune`` against a grid search that spends the same number of rollouts.

From the scenario's own gains, a grid of scale factors, one factor per tuned field
(``--factors``: the same list for every field; the product grid), each point run on
the same training trajectories as ``tune`` uses (the same seeds, payloads and metric:
the Frobenius norm of the tracking error at the metric rate, averaged); the point best
on the training trajectories is then run on the held-out ones and set beside the
tuned gains' held-out error. The tuning run is read from ``--tune DIR/report.json``;
where that report does not exist yet, ``tune`` runs there first with ``--iterations``,
``--truncate-s``, ``--train`` and ``--heldout``.

    python studies/tuning/tune_vs_grid.py --scenario baxter-exp1 --params lam ks P \\
        --set duration_s=5 --iterations 50 --truncate-s 0.1 --tune runs/tune15 \\
        --factors 0.5 1 2 4 --out studies/tuning/records/DATE-DEVICE-tune-vs-grid.json

The grid's rollouts run as one vmapped program (all points by all training
trajectories), then the best point once on the held-out trajectories.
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
from nacjax.tuning.tune import (
    HELDOUT_SEED,
    TuneConfig,
    resolve_params,
    trajectories,
    tune,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="baxter-exp1")
    ap.add_argument("--params", nargs="+", default=["lam", "ks", "P"])
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--factors", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    ap.add_argument("--tune", type=Path, required=True, help="the tuning run's folder")
    ap.add_argument("--iterations", type=int, default=50, help="for a tuning run not yet made")
    ap.add_argument("--truncate-s", type=float, default=0.0, dest="truncate_s")
    ap.add_argument("--truncate-law-s", type=float, default=None, dest="truncate_law_s")
    ap.add_argument("--train", type=int, default=4, help="training trajectories (a new run)")
    ap.add_argument("--heldout", type=int, default=4, help="held-out trajectories (a new run)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    config = differentiable(ex.get_config(args.scenario, ex.parse_set(args.set)))

    report_path = args.tune / "report.json"
    if not report_path.exists():
        tune(
            config,
            args.params,
            args.tune,
            TuneConfig(
                iterations=args.iterations,
                truncate_s=args.truncate_s,
                truncate_law_s=args.truncate_law_s,
                n_train=args.train,
                n_heldout=args.heldout,
            ),
        )
    report = json.loads(report_path.read_text())
    tc = TuneConfig(**report["tune"])
    paths = resolve_params(config, args.params)
    if paths != report["params"]:
        raise SystemExit(f"{report_path} tuned {report['params']}, not {paths}")

    train = trajectories(config, range(tc.seed + 1, tc.seed + 1 + tc.n_train), tc.payload_spread)
    held = trajectories(config, range(HELDOUT_SEED, HELDOUT_SEED + tc.n_heldout), tc.payload_spread)
    tr_in, tr_sched = batch_inputs(train)
    ho_in, ho_sched = batch_inputs(held)
    one = jax.tree_util.tree_map(lambda x: x[0], (tr_in, tr_sched))
    space = param_space(paths, *one)
    z0 = np.asarray(space.read(*one))
    _, loss = closed_loop_loss(config, space, "forward")
    evaluate = _xla.jit(lambda z, i, s: loss(z, i, s)[0])
    over_points = _xla.jit(jax.vmap(lambda z, i, s: loss(z, i, s)[0], in_axes=(0, None, None)))

    points = list(itertools.product(args.factors, repeat=len(paths)))
    sizes = [int(np.prod(s)) for s in space.shapes]
    zs = np.stack(
        [z0 + np.repeat(np.log(np.asarray(p, dtype=np.float64)), sizes) for p in points]
    ).astype(np.float32)
    zs = np.asarray(space.clip(jnp.asarray(zs)))
    t0 = time.perf_counter()
    train_loss = np.asarray(jax.block_until_ready(over_points(zs, tr_in, tr_sched)))
    grid_s = time.perf_counter() - t0
    finite = np.where(np.isfinite(train_loss), train_loss, np.inf)
    best = int(np.argmin(finite))
    held_best = float(evaluate(jnp.asarray(zs[best]), ho_in, ho_sched))
    held_start = float(evaluate(jnp.asarray(z0), ho_in, ho_sched))

    n_tune_rollouts = tc.n_train * (len(report["loss"]) + 2 * (tc.grad_check or 0))
    result = {
        "command": "python studies/tuning/tune_vs_grid.py " + " ".join(argv or sys.argv[1:]),
        "scenario": config.name,
        "params": paths,
        "numbers_tuned": space.size,
        "overrides": args.set,
        "tune": {
            "report": str(report_path),
            "iterations": len(report["loss"]),
            "truncate_s": tc.truncate_s,
            "truncate_law_s": tc.truncate_law_s,
            "rollouts": n_tune_rollouts,
            "train_final": report["train"]["final"],
            "heldout_initial": report["heldout"]["initial"],
            "heldout_final": report["heldout"]["final"],
            "heldout_improvement": report["heldout_improvement"],
            "s_per_iteration": report["s_per_iteration"],
            "final": report["final"],
        },
        "grid": {
            "factors": args.factors,
            "points": len(points),
            "rollouts": len(points) * tc.n_train,
            "best_factors": dict(zip(paths, points[best], strict=True)),
            "train_best": float(train_loss[best]),
            "train_start": float(train_loss[points.index((1.0,) * len(paths))])
            if (1.0,) * len(paths) in points
            else None,
            "diverged_points": int(np.sum(~np.isfinite(train_loss))),
            "heldout_start": held_start,
            "heldout_best": held_best,
            "heldout_improvement": held_start / held_best if held_best > 0 else float("nan"),
            "first_call_s": grid_s,
            "train_loss": [float(x) for x in train_loss],
        },
        "tune_below_grid": report["heldout"]["final"] < held_best,
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "jax": jax.__version__,
        "date": time.strftime("%Y-%m-%d"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in ("tune", "grid", "tune_below_grid")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
