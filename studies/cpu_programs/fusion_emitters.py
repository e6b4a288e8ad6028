"""The XLA:CPU fusion emitters on and off, for programs that hold no MJX.

nacjax turns the emitters off for MJX programs (``nacjax/_xla.py``); this times what
they are worth where no MJX is in the program, each case compiled both ways in one
process and called alternately (medians of ``--repeats``), with the outputs compared:

* ``tanh``: ``tanh(H W)`` for ``H`` ``(1792, 100)``, ``W`` ``(100, 200)`` (one layer
  of a slow update's batch of 256 samples), against ``H W`` alone;
* ``fast loop``: the bench's learning workload (25 s of baxter-exp2-ideal, MuJoCo C
  physics) at ``--batch`` with its updates off (``first_update_s = inf``);
* ``slow update``: one update on a full 2500-sample buffer, vmapped over ``--batch``.

    python studies/cpu_programs/fusion_emitters.py --batch 16 --repeats 3 --out studies/cpu_programs/records
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla
from nacjax.bench.timing import result_header, write_result
from nacjax.bench.workloads import random_full_buffer, workload_config
from nacjax.experiments import get_config, with_overrides
from nacjax.loops.slow import make_slow_rollout
from nacjax.loops.slow_update import slow_update
from nacjax.scenario.program import batch_inputs

FLAG = _xla.FLAG  # the option nacjax sets off for MJX programs


def both_ways(fun, args, repeats):
    """``{off, on}`` medians (s) and the largest difference of their outputs."""
    compiled = {
        k: jax.jit(fun, compiler_options={FLAG: on}).lower(*args).compile()
        for k, on in (("off", False), ("on", True))
    }
    outs = {k: jax.block_until_ready(c(*args)) for k, c in compiled.items()}
    times = {k: [] for k in compiled}
    for _ in range(repeats):
        for k, c in compiled.items():
            t = time.perf_counter()
            jax.block_until_ready(c(*args))
            times[k].append(time.perf_counter() - t)
    diff = max(
        float(jnp.max(jnp.abs(jnp.asarray(a, jnp.float32) - jnp.asarray(b, jnp.float32))))
        for a, b in zip(
            jax.tree_util.tree_leaves(outs["off"]),
            jax.tree_util.tree_leaves(outs["on"]),
            strict=True,
        )
    )
    off, on = (float(np.median(times[k])) for k in ("off", "on"))
    return {"off_s": off, "on_s": on, "off_over_on": off / on, "max_abs_difference": diff}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "records")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    h = jnp.asarray(rng.normal(size=(1792, 100)), jnp.float32)
    w = jnp.asarray(rng.normal(size=(100, 200)), jnp.float32) / 10
    rows = {
        "matmul": both_ways(lambda h, w: h @ w, (h, w), 20 * args.repeats),
        "tanh(matmul)": both_ways(lambda h, w: jnp.tanh(h @ w), (h, w), 20 * args.repeats),
    }

    cfg = workload_config("learning", {"run.physics": "c"})
    none = with_overrides(cfg, {"first_update_s": math.inf})
    plant = cfg.make_plant()
    slow_cfg = dataclasses.replace(cfg.slow(), log="blocks", metric_stride=cfg.metric_stride())
    run = make_slow_rollout(plant, cfg.make_controller(plant), cfg.loop(), slow_cfg, batched=True)
    inputs, _ = batch_inputs([cfg] * args.batch)
    _, schedule = batch_inputs([none] * args.batch)
    rows["fast loop (C physics, no updates)"] = both_ways(run, (inputs, schedule), args.repeats)

    exp2 = get_config("baxter-exp2-ideal")
    net, params = exp2.network_and_params()
    up = exp2.slow().update
    gains = exp2.slow_schedule().update
    buf = random_full_buffer(exp2.slow().buffer_capacity, net.config.n_joints)
    bufs = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (args.batch, *x.shape)), buf)
    keys = jax.random.split(jax.random.PRNGKey(0), args.batch)
    update = jax.vmap(
        lambda reg, a, b, k: slow_update(net, up, reg, a, b, 0.01, k, gains)[0],
        in_axes=(None, None, 0, 0),
    )
    rows["slow update (vmapped)"] = both_ways(
        update, (params.regressor, params.a, bufs, keys), args.repeats
    )

    result = {**result_header("studies/cpu_programs/fusion_emitters.py", argv), "batch": args.batch}
    result["rows"] = rows
    lines = [
        f"# XLA:CPU fusion emitters off and on — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}); batch {args.batch} for the "
        "loop and the update; medians, the two compilations called alternately.",
        "",
        "| program | emitters off s | on s | off / on | largest output difference |",
        "|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['off_s']:.4g} | {r['on_s']:.4g} | {r['off_over_on']:.2f} | "
            f"{r['max_abs_difference']:.3g} |"
        )
    stem = write_result(args.out, "fusion_emitters", result, "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"written {stem}.json/.md")


if __name__ == "__main__":
    main()
