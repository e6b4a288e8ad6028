"""The device memory one slow update asks for, per rollout, against the buffer's size.

The scenario's slow update alone (its network, settings and gains), on a random full
buffer of ``C`` samples, under ``vmap`` over ``B`` rollouts: compiled, not run, and XLA's
memory analysis of the program read (temporaries per rollout). The whole program's
temporaries (``benchmarks/compile_memory.py``) are set against these.

    python benchmarks/update_memory.py --capacities 2500,500 --batches 2,4
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp

from nacjax.bench.workloads import random_full_buffer
from nacjax.loops.slow_update import slow_update
from nacjax.scenario import get_config


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="baxter-exp2")
    ap.add_argument("--capacities", default="2500,500")
    ap.add_argument("--batches", default="2,4")
    args = ap.parse_args(argv)
    cfg = get_config(args.scenario)
    net, params = cfg.network_and_params()
    update, gains = cfg.slow().update, cfg.slow_schedule().update

    def one(buf, key):
        return slow_update(net, update, params.regressor, params.a, buf, 0.01, key, gains)

    for capacity in (int(c) for c in args.capacities.split(",")):
        for batch in (int(b) for b in args.batches.split(",")):
            buf = random_full_buffer(capacity, net.config.n_joints)
            bufs = jax.tree_util.tree_map(lambda x: jnp.stack([x] * batch), buf)  # noqa: B023
            keys = jax.random.split(jax.random.PRNGKey(0), batch)
            m = jax.jit(jax.vmap(one)).lower(bufs, keys).compile().memory_analysis()
            row = {
                "capacity": capacity,
                "batch": batch,
                "temp_bytes": m.temp_size_in_bytes,
                "temp_bytes_per_rollout": m.temp_size_in_bytes / batch,
                "device": str(jax.devices()[0].device_kind),
            }
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
