"""What one slow update costs inside the closed loop, against the same update alone.

The bench's learning workload (``nacjax bench --quick``: 5 s of baxter-exp2-ideal,
two slow updates) at batch 1. One compiled learning program runs twice, with its
schedule's updates and without them (``first_update_s = inf``: the same program,
the update's branch never taken); the difference over the number of updates is one
update's cost in the loop. Beside it, in the same process: the update alone, jitted,
on the buffer the loop has at its first update (unbatched, and vmapped over a batch
of one as the loop runs it), and the sequential MuJoCo C + NumPy baseline of
``nacjax bench`` with and without its updates: the fast loops' times compared with
the update's cost taken out of both.

    python studies/cpu_programs/update_in_loop.py --out studies/cpu_programs/records
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import jax
import numpy as np

from nacjax.bench.baselines import run_baseline
from nacjax.bench.timing import result_header, time_calls, timed, write_result
from nacjax.bench.workloads import QUICK_EXP2, baseline_warm_up, n_updates, workload_config
from nacjax.loops.slow_update import slow_update
from nacjax.scenario import program, with_overrides
from nacjax.scenario.program import batch_inputs


def measure(physics: str, repeats: int) -> dict:
    cfg = workload_config("learning", {**QUICK_EXP2, "run.physics": physics})
    none = with_overrides(cfg, {"first_update_s": math.inf})
    plant, controller, fn = program(cfg, log="blocks")
    inputs, schedule = batch_inputs([cfg])
    _, schedule_none = batch_inputs([none])
    compile_s, with_s, with_spread, compiled = timed(fn, inputs, schedule, repeats=repeats)
    without_s, without_spread = time_calls(compiled, inputs, schedule_none, repeats=repeats)
    updates = n_updates(cfg)

    # the buffer the loop holds at its first update: run up to it with collection on
    first = with_overrides(cfg, {"duration_s": cfg.schedule.first_update_s, "first_update_s": 1e9})
    _, _, fn_first = program(first, log="blocks")
    carry, _, _ = fn_first(*batch_inputs([first]))
    buf0 = jax.tree_util.tree_map(lambda x: x[0], carry.buffer)
    reg0 = jax.tree_util.tree_map(lambda x: x[0], carry.slow.active)
    a0 = carry.fast.ctrl.a_hat[0]
    slow_cfg = cfg.slow()
    gains = cfg.slow_schedule().update
    dt = plant.control_dt * slow_cfg.buffer_stride
    key = jax.random.PRNGKey(0)

    def one(reg, a, b, k):
        return slow_update(controller.network, slow_cfg.update, reg, a, b, dt, k, gains)

    alone = jax.jit(one)
    _, alone_s, alone_spread, _ = timed(alone, reg0, a0, buf0, key, repeats=repeats)
    batched = jax.jit(jax.vmap(one))
    expand = lambda t: jax.tree_util.tree_map(lambda x: x[None], t)  # noqa: E731
    _, vmapped_s, vmapped_spread, _ = timed(
        batched, *(expand(x) for x in (reg0, a0, buf0, key)), repeats=repeats
    )
    in_loop = (with_s - without_s) / updates

    net, params = cfg.network_and_params()
    run_baseline(baseline_warm_up(cfg), plant, net, params, 1, "sequential")
    base = {}
    for name, c in (("with", cfg), ("without", none)):
        base[name] = float(
            np.median([run_baseline(c, plant, net, params, 1, "sequential")[0] for _ in range(3)])
        )
    return {
        "physics": plant.physics,
        "sim_s": cfg.run.duration_s,
        "updates": updates,
        "update_steps": slow_cfg.update.steps,
        "update_batch_size": slow_cfg.update.batch_size,
        "buffer_samples": int(buf0.count),
        "compile_s": round(compile_s, 2),
        "rollout_with_updates_s": with_s,
        "rollout_without_updates_s": without_s,
        "spread_s": max(with_spread, without_spread),
        "update_in_loop_s": in_loop,
        "update_alone_s": alone_s,
        "update_alone_vmapped_s": vmapped_s,
        "alone_spread_s": max(alone_spread, vmapped_spread),
        "in_loop_over_alone": in_loop / alone_s,
        "baseline_with_updates_s": base["with"],
        "baseline_without_updates_s": base["without"],
        "baseline_update_s": (base["with"] - base["without"]) / updates,
        "ratio_with_updates": base["with"] / with_s,
        "ratio_without_updates": base["without"] / without_s,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "records")
    ap.add_argument("--physics", nargs="+", default=["c", "mjx"])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    rows = [measure(p, args.repeats) for p in args.physics]
    result = {**result_header("studies/cpu_programs/update_in_loop.py", argv), "rows": rows}
    lines = [
        f"# One slow update in the loop and alone — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}). Bench workload (5 s, "
        "batch 1); medians of the repeats after a warm-up.",
        "",
        "| physics | rollout with updates s | without s | updates | one update in the loop s "
        "| alone s | alone, vmapped (batch 1) s | in loop / alone |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['physics']} | {r['rollout_with_updates_s']:.3f} | "
            f"{r['rollout_without_updates_s']:.3f} | {r['updates']} | "
            f"{r['update_in_loop_s']:.3f} | {r['update_alone_s']:.3f} | "
            f"{r['update_alone_vmapped_s']:.3f} | {r['in_loop_over_alone']:.2f} |"
        )
    lines += [
        "",
        "Against the sequential MuJoCo C + NumPy baseline (the same workload, batch 1; its "
        "updates call the same jitted slow update), baseline time / nacjax time:",
        "",
        "| physics | baseline with updates s | without s | its update s "
        "| ratio with updates | ratio without (the fast loops alone) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['physics']} | {r['baseline_with_updates_s']:.3f} | "
            f"{r['baseline_without_updates_s']:.3f} | {r['baseline_update_s']:.3f} | "
            f"{r['ratio_with_updates']:.2f} | {r['ratio_without_updates']:.2f} |"
        )
    stem = write_result(args.out, "update_in_loop", result, "\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"written {stem}.json/.md")


if __name__ == "__main__":
    main()
