"""How far the slow updates bound nacjax's lead over the threaded CPU baseline.

The bench's learning workload (``nacjax bench``: 25 s of baxter-exp2-ideal, two slow
updates, MuJoCo C physics) at each batch, timed four ways in one process:

* nacjax with its updates, and the same compiled program with none
  (``first_update_s = inf``: the update's branch never taken);
* the threaded MuJoCo C + NumPy baseline with its updates, and without.

Both sides call the same slow update (``nacjax.loops.slow_update``; the baseline
through a jitted ``vmap`` over its rollouts), so its cost is common to both. The
table gives the ratio with updates (what ``nacjax bench`` reports), the ratio of the
fast loops alone, and the bound: the ratio nacjax would reach if its fast loop cost
nothing (baseline time with updates over nacjax's update time alone).

    python benchmarks/update_share.py --batches 16 64 --out benchmarks/results
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from nacjax.bench.baselines import run_baseline
from nacjax.bench.timing import result_header, time_calls, write_result
from nacjax.bench.workloads import baseline_warm_up, n_updates, workload_config
from nacjax.scenario import program, with_overrides
from nacjax.scenario.program import batch_inputs


def measure(batch: int, repeats: int) -> dict:
    cfg = workload_config("learning", {"run.physics": "c"})
    none = with_overrides(cfg, {"first_update_s": math.inf})
    plant, controller, fn = program(cfg, log="blocks")
    inputs, schedule = batch_inputs([cfg] * batch)
    _, schedule_none = batch_inputs([none] * batch)
    t = time.perf_counter()
    compiled = fn.lower(inputs, schedule).compile()
    compile_s = time.perf_counter() - t
    with_s, with_spread = time_calls(compiled, inputs, schedule, repeats=repeats)
    without_s, without_spread = time_calls(compiled, inputs, schedule_none, repeats=repeats)

    net, params = cfg.network_and_params()
    run_baseline(baseline_warm_up(cfg), plant, net, params, batch, "threaded")
    base = {
        name: min(run_baseline(c, plant, net, params, batch, "threaded")[0] for _ in range(repeats))
        for name, c in (("with", cfg), ("without", none))
    }
    steps = batch * cfg.n_ticks * plant.n_substeps
    updates_s = with_s - without_s
    return {
        "batch": batch,
        "physics": plant.physics,
        "sim_s": cfg.run.duration_s,
        "updates_per_rollout": n_updates(cfg),
        "compile_s": round(compile_s, 2),
        "nacjax_with_updates_s": with_s,
        "nacjax_without_updates_s": without_s,
        "nacjax_spread_s": max(with_spread, without_spread),
        "nacjax_updates_s": updates_s,
        "threaded_with_updates_s": base["with"],
        "threaded_without_updates_s": base["without"],
        "threaded_updates_s": base["with"] - base["without"],
        "nacjax_env_steps_per_s": steps / with_s,
        "threaded_env_steps_per_s": steps / base["with"],
        "ratio_with_updates": base["with"] / with_s,
        "ratio_fast_loops": base["without"] / without_s,
        "ratio_bound_free_fast_loop": base["with"] / updates_s,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    rows = []
    for b in args.batches:
        rows.append(measure(b, args.repeats))
        print(rows[-1], flush=True)
    result = {**result_header("benchmarks/update_share.py", argv), "rows": rows}
    lines = [
        f"# The slow updates' share of the batched bench — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}). Bench learning workload "
        f"(25 s, two slow updates per rollout, MuJoCo C physics); nacjax times are medians, "
        f"the baseline's the fastest of the repeats.",
        "",
        "| batch | nacjax with updates s | without s | its updates s | threaded with s "
        "| without s | its updates s | ratio with updates | fast loops alone "
        "| bound (nacjax's fast loop free) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['batch']} | {r['nacjax_with_updates_s']:.2f} | "
            f"{r['nacjax_without_updates_s']:.2f} | {r['nacjax_updates_s']:.2f} | "
            f"{r['threaded_with_updates_s']:.2f} | {r['threaded_without_updates_s']:.2f} | "
            f"{r['threaded_updates_s']:.2f} | {r['ratio_with_updates']:.2f} | "
            f"{r['ratio_fast_loops']:.2f} | {r['ratio_bound_free_fast_loop']:.2f} |"
        )
    stem = write_result(args.out, "update_share", result, "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"written {stem}.json/.md")


if __name__ == "__main__":
    main()
