"""Benchmark: the slow update with one network pass per sample against two.

The symmetric network averages ``Y`` over both orders of its velocity slots; the
slow update's samples carry the measured velocity in both slots, so one pass
(:meth:`RegressorNetwork.sample_regressor`) gives the same ``Y`` as the two of
:meth:`RegressorNetwork.regressor`. This times one ``baxter-exp2`` update on a
full random buffer both ways, alternating, in one process, optionally vmapped
over a batch of rollouts, and checks that both give the same update.

    python studies/cpu_programs/slow_update_passes.py [--batch 1] [--repeats 5]

Writes ``<out>/<date>-<device>-slow_update_passes.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax.bench.timing import result_header, timed, write_result
from nacjax.bench.workloads import random_full_buffer
from nacjax.experiments import get_config
from nacjax.loops.slow_update import slow_update


class TwoPasses:
    """The network with the sample regressor evaluated as the full two-pass one."""

    def __init__(self, network):
        self.network = network

    def sample_regressor(self, regressor_params, q, qd, qdd):
        return self.network.regressor(regressor_params, qd, q, qd, qdd)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1, help="rollouts, vmapped (1: no vmap)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=2, help="alternating rounds of both")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "records")
    args = ap.parse_args(argv)

    cfg = get_config("baxter-exp2-ideal")
    net, params = cfg.network_and_params()
    slow_cfg = cfg.slow()
    gains = cfg.slow_schedule().update
    buf = random_full_buffer(slow_cfg.buffer_capacity, net.config.n_joints)
    dt_buf = slow_cfg.buffer_stride / cfg.run.control_hz
    args_ = (params.regressor, params.a, buf, jax.random.PRNGKey(0))
    if args.batch > 1:
        rep = lambda t: jax.tree_util.tree_map(  # noqa: E731
            lambda x: jnp.broadcast_to(x, (args.batch, *x.shape)), t
        )
        args_ = (*map(rep, args_[:3]), jax.random.split(args_[3], args.batch))

    def make(network):
        f = lambda reg, a, b, k: slow_update(network, slow_cfg.update, reg, a, b, dt_buf, k, gains)  # noqa: E731
        return jax.jit(jax.vmap(f) if args.batch > 1 else f)

    rows: dict = {"two passes": [], "one pass": []}
    outs = {}
    for _ in range(args.rounds):
        for name, network in (("two passes", TwoPasses(net)), ("one pass", net)):
            c, r, s, compiled = timed(make(network), *args_, repeats=args.repeats)
            rows[name].append({"compile_s": c, "run_s": r, "spread_s": s})
            outs[name] = compiled(*args_)
    (w2, i2), (w1, i1) = outs["two passes"], outs["one pass"]
    diff = max(
        float(jnp.max(jnp.abs(a - b)))
        for a, b in zip(jax.tree_util.tree_leaves(w1), jax.tree_util.tree_leaves(w2), strict=True)
    )
    best = {k: min(x["run_s"] for x in v) for k, v in rows.items()}
    result = {
        **result_header("studies/cpu_programs/slow_update_passes.py", argv),
        "batch": args.batch,
        "steps": slow_cfg.update.steps,
        "batch_size": slow_cfg.update.batch_size,
        "buffer": slow_cfg.buffer_capacity,
        "rounds": rows,
        "speedup": best["two passes"] / best["one pass"],
        "max_weight_difference": diff,
        "mse_after": {
            "two passes": float(np.mean(i2.mse_after)),
            "one pass": float(np.mean(i1.mse_after)),
        },
    }
    md = [
        f"# Slow update, one pass against two — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}). One `baxter-exp2` update "
        f"({result['steps']} Adam steps of {result['batch_size']} samples, buffer "
        f"{result['buffer']}), batch {args.batch}; median of {args.repeats} calls per round, "
        "rounds alternate.",
        "",
        "| network passes | " + " | ".join(f"round {i + 1} s" for i in range(args.rounds)) + " |",
        "|---|" + "---|" * args.rounds,
    ]
    for name, rs in rows.items():
        md.append(f"| {name} | " + " | ".join(f"{x['run_s']:.3f}" for x in rs) + " |")
    md += [
        "",
        f"Speed-up (best round each): {result['speedup']:.2f}×. Largest difference of the "
        f"updated weights: {diff:.2e}; buffer MSE after: {result['mse_after']['two passes']:.6g} "
        f"(two) / {result['mse_after']['one pass']:.6g} (one).",
    ]
    write_result(args.out, "slow_update_passes", result, "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
