"""Benchmark: building a batch's inputs, stacked on the device or on the host.

:func:`nacjax.scenario.program.batch_inputs` makes one config's traced inputs
per rollout, then stacks them leaf by leaf. This times, for the ``nacjax bench``
workload, the per-config inputs and the two ways of stacking them in the same
process: ``jnp.stack`` (one concatenation with ``batch`` operands, compiled per
leaf shape) and the host ``np.stack`` with one transfer per leaf that
:func:`nacjax.scenario.common.stack_trees` uses, and checks they are equal.

    python studies/cpu_programs/stack_inputs.py [--batches 256 1024 4096]

Writes ``<out>/<date>-<device>-stack_inputs.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax.bench.timing import result_header, write_result
from nacjax.bench.workloads import QUICK_EXP2, workload_config
from nacjax.scenario.common import stack_trees
from nacjax.scenario.program import program


def device_stack(trees):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)


def seconds(fn, *args):
    t = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return time.perf_counter() - t, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[256, 1024, 4096])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "records")
    args = ap.parse_args(argv)
    cfg = workload_config("learning", QUICK_EXP2)
    plant, _, _ = program(cfg, log="blocks")
    rows = []
    for b in args.batches:
        per_config, pairs = seconds(lambda b=b: [cfg.traced_inputs(plant) for _ in range(b)])
        trees = [p[0] for p in pairs]
        host_s, host = seconds(stack_trees, trees)
        device_s, dev = seconds(device_stack, trees)
        equal = all(
            np.array_equal(x, y) and x.dtype == y.dtype
            for x, y in zip(
                jax.tree_util.tree_leaves(host), jax.tree_util.tree_leaves(dev), strict=True
            )
        )
        rows.append(
            {
                "batch": b,
                "per_config_inputs_s": per_config,
                "host_stack_s": host_s,
                "device_stack_s": device_s,
                "equal": equal,
                "leaves": len(jax.tree_util.tree_leaves(host)),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    result = {
        **result_header("studies/cpu_programs/stack_inputs.py", argv),
        "rows": rows,
    }
    md = [
        f"# Batch inputs: host against device stacking — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}). The `nacjax bench` workload's "
        f"rollout inputs ({rows[0]['leaves']} leaves), one call each (first call: compiles included).",
        "",
        "| batch | per-config inputs s | `np.stack` (host) s | `jnp.stack` (device) s | equal |",
        "|---|---|---|---|---|",
    ]
    md += [
        f"| {r['batch']} | {r['per_config_inputs_s']:.2f} | {r['host_stack_s']:.2f} | "
        f"{r['device_stack_s']:.2f} | {r['equal']} |"
        for r in rows
    ]
    write_result(args.out, "stack_inputs", result, "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
