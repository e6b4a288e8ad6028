"""How long building a batch's traced inputs takes (host-side set-up before a program
runs), today's :func:`nacjax.scenario.program.batch_inputs` against the per-rollout
path it replaced (``traced_inputs`` per config on the default device, stacked leaf by
leaf), in the same run, on the bench's workload.

Three batches per size: ``same`` (the bench's: every rollout one config), ``seeds``
(every rollout its own ``run.seed``: its own noise key) and ``references`` (every
rollout its own ``reference.seed``: its own reference and initial state). Each row
checks that both paths give the same arrays, bit for bit. Medians over ``--repeats``
(after one warm-up call that compiles the plant's reset).

    python benchmarks/batch_inputs.py --batches 4096 16384 --repeats 3 \\
        --out benchmarks/results/DATE-DEVICE-batch_inputs.json
"""

from __future__ import annotations

import argparse
import datetime
import json
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax.bench.workloads import workload_config
from nacjax.experiments import get_config, with_overrides
from nacjax.scenario.fields import static_key
from nacjax.scenario.program import _plant, batch_inputs


def per_rollout(configs):
    """The path batch_inputs took before: every config built on the default device,
    stacked on the host."""
    plant, reset_fn = _plant(configs[0], static_key(configs[0]))
    pairs = [c.traced_inputs(plant) for c in configs]
    stack = lambda trees: jax.tree_util.tree_map(  # noqa: E731
        lambda *xs: jnp.asarray(np.stack(xs)), *trees
    )
    inputs = stack([p[0] for p in pairs])
    return inputs.replace(initial=reset_fn(inputs.q0)), stack([p[1] for p in pairs])


def seconds(fn, configs, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(configs))
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), out


def same_arrays(a, b) -> bool:
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(
        np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb, strict=True)
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", type=int, nargs="*", default=[1024, 4096])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--baseline-max", type=int, default=16384, help="largest batch timed the old way"
    )
    ap.add_argument(
        "--small",
        type=int,
        nargs="*",
        default=[],
        help="also time one call at each of these batch sizes of baxter-exp1, each size new "
        "(what a batch size not seen before costs: the suite makes hundreds of such calls)",
    )
    ap.add_argument(
        "--physics",
        choices=["auto", "c", "mjx"],
        default="auto",
        help="run.physics of every config (mjx: the reset is MJX's forward pass)",
    )
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    physics = {"run.physics": args.physics}
    cfg = with_overrides(workload_config("learning"), physics)
    jax.block_until_ready(batch_inputs([cfg] * 2))  # compiles the reset
    rows = []
    if args.small:
        exp1 = get_config("baxter-exp1", physics)
        jax.block_until_ready(batch_inputs([exp1]))  # compiles its reset
        first = []
        for b in args.small:
            configs = [with_overrides(exp1, {"run.seed": i}) for i in range(b)]
            t0 = time.perf_counter()
            jax.block_until_ready(batch_inputs(configs))
            first.append(time.perf_counter() - t0)
        rows.append({"small_batches": args.small, "physics": args.physics, "first_call_s": first})
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    for b in args.batches:
        for kind in ("same", "seeds", "references"):
            field = {"seeds": "run.seed", "references": "reference.seed"}.get(kind)
            configs = (
                [cfg] * b if field is None else [with_overrides(cfg, {field: i}) for i in range(b)]
            )
            med, lo, hi, new = seconds(batch_inputs, configs, args.repeats)
            row = {"batch": b, "configs": kind, "batch_inputs_s": [med, lo, hi]}
            if b <= args.baseline_max:
                bmed, blo, bhi, old = seconds(per_rollout, configs, 1 if b > 4096 else args.repeats)
                row.update(
                    per_rollout_s=[bmed, blo, bhi],
                    speedup=bmed / med,
                    bit_identical=same_arrays(new, old),
                )
            rows.append(row)
            print(json.dumps(row), file=sys.stderr, flush=True)
    record = {
        "date": datetime.date.today().isoformat(),
        "device": str(jax.devices()[0].device_kind),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "command": "python " + " ".join(sys.argv),
        "rows": rows,
    }
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1))
    print(json.dumps(record, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
