"""Benchmark: where the closed loop's time goes, per batch size.

For the ``nacjax bench`` stress workload (``baxter-exp2-ideal`` compressed; ``--quick``:
5 s rollouts with two slow updates) or, with ``--paper``, the paper's workload
(``baxter-exp2`` in 60 s rollouts with two updates, ``workload_config("paper")``) and
each batch size, in one process:

* ``learning``: the full program (adaptive control, buffer, two slow updates);
* ``no-updates``: the same compiled program with the first update at infinity
  (the fast loop with its buffer and weight bookkeeping, no update computed);
* ``update``: one slow update alone, vmapped over the batch, on a full buffer of
  the workload's size;
* ``plant``: the plant alone driven by a fixed command sequence (no controller),
  batched as the closed loop is (:func:`nacjax.plants.idle_limits.vmap_rollouts`).

Then one traced run of ``learning`` per batch (``jax.profiler``) whose device
events are summed per XLA op and mapped to the JAX source of that op (the HLO
metadata), so the table says which part of the program costs what.

    python benchmarks/closed_loop_profile.py --batches 256 4096 --quick

Writes ``<out>/<date>-<device>-closed_loop_profile.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import re
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import plants
from nacjax.bench.timing import (
    result_header,
    time_calls,
    timed,
    write_result,
)
from nacjax.bench.workloads import (
    PAPER_EXP2,
    PAPER_UPDATE,
    QUICK_EXP2,
    SHORT_EXP2,
    n_updates,
    random_full_buffer,
    workload_config,
)
from nacjax.loops.slow_update import slow_update
from nacjax.plants.idle_limits import vmap_rollouts
from nacjax.precision import full_float32_by_default
from nacjax.scenario import program
from nacjax.scenario.program import batch_inputs

ROOT = Path(__file__).resolve().parents[1]

_META = re.compile(r'^\s*(?:ROOT )?%?([\w.\-]+) = .*?op_name="([^"]+)"', re.M)


def _source_of(hlo_text: str) -> dict[str, str]:
    """HLO instruction name -> the JAX op name stack it came from."""
    return {m.group(1): m.group(2) for m in _META.finditer(hlo_text)}


def _short(op_name: str) -> str:
    """The informative tail of a JAX name stack (drop jit/while/body wrappers)."""
    parts = [p for p in op_name.split("/") if not re.match(r"^(jit|while|body|cond|vmap)\b", p)]
    return "/".join(parts[-4:]) or op_name


def device_op_times(compiled, args, top: int = 25) -> dict:
    """Trace one call of ``compiled``; device time per XLA op (ms) and its source."""
    trace_dir = tempfile.mkdtemp(prefix="nacjax-trace-")
    jax.profiler.start_trace(trace_dir)
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(*args))
    wall = time.perf_counter() - t0
    jax.profiler.stop_trace()
    files = glob.glob(f"{trace_dir}/**/*.xplane.pb", recursive=True)
    if not files:
        return {"error": "no trace written"}
    data = jax.profiler.ProfileData.from_file(files[-1])
    totals: collections.Counter = collections.Counter()
    counts: collections.Counter = collections.Counter()
    planes = [p for p in data.planes if p.name.startswith("/device:")]
    for plane in planes:
        lines = [ln for ln in plane.lines if ln.name == "XLA Ops"] or list(plane.lines)
        for line in lines:
            for ev in line.events:
                totals[ev.name] += ev.duration_ns
                counts[ev.name] += 1
    if not planes:
        return {"error": "no device plane in the trace (CPU backend?)", "wall_s": wall}
    src = _source_of(compiled.as_text())
    total = sum(totals.values())
    by_source: collections.Counter = collections.Counter()
    for name, ns in totals.items():
        by_source[_short(src.get(name, name))] += ns
    return {
        "wall_s": wall,
        "device_ms": total / 1e6,
        "ops": [
            {
                "op": name,
                "source": _short(src.get(name, "?")),
                "ms": ns / 1e6,
                "calls": counts[name],
                "share": ns / max(total, 1),
            }
            for name, ns in totals.most_common(top)
        ],
        "by_source": [
            {"source": s, "ms": ns / 1e6, "share": ns / max(total, 1)}
            for s, ns in by_source.most_common(top)
        ],
    }


def _update_inputs(cfg, batch: int):
    net, params = cfg.network_and_params()
    slow_cfg = cfg.slow()
    gains = cfg.slow_schedule().update
    buf = random_full_buffer(slow_cfg.buffer_capacity, net.config.n_joints)
    rep = lambda t: jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), t)  # noqa: E731
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    dt_buf = slow_cfg.buffer_stride / cfg.run.control_hz
    fn = jax.jit(
        jax.vmap(
            lambda reg, a, b, k: slow_update(net, slow_cfg.update, reg, a, b, dt_buf, k, gains)[0]
        )
    )
    return fn, (rep(params.regressor), rep(params.a), rep(buf), keys)


def harness_centre(plant, margin: float = 0.3) -> np.ndarray:
    """Where the plant-alone harness holds each joint: 0 where that is ``margin`` inside
    the joint's range, else the nearest point that is (a ±0.2 rad wave around 0 put
    Baxter's e1, range [-0.05, 2.62], on its lower limit: the limit rows were then built
    at every step, and the plant alone ran slower than the whole closed loop)."""
    lo, hi = (np.asarray(x, np.float64) for x in np.asarray(plant.joint_range).T)
    return np.clip(0.0, lo + margin, hi - margin)


def _plant_inputs(cfg, batch: int):
    plant, _, _ = program(cfg, log="blocks")
    n = plant.n_joints
    ticks = cfg.n_ticks
    centre = harness_centre(plant)
    wave = 0.2 * np.sin(np.linspace(0, 6, ticks))[:, None] * np.ones(n)
    cmd = jnp.asarray(centre + wave, jnp.float32)
    variation, _ = plants.randomize(plant, jax.random.PRNGKey(0), batch)
    state = plants.reset(plant, jnp.asarray(centre, jnp.float32))

    def one(v, s, u):
        s, meas = plants.rollout(plant, v, s, u)
        return meas.q[-1]

    # batched as the closed loop batches it (idle limit rows skipped where it skips them)
    return jax.jit(vmap_rollouts(one, in_axes=(0, None, None))), (variation, state, cmd)


def profile_batch(
    batch: int,
    workload,
    repeats: int,
    trace: bool,
    row: dict,
    save,
    loop_only=False,
    sets=None,
    plant_only=False,
) -> dict:
    """Fill ``row`` part by part, calling ``save()`` after each (a run cut short keeps
    the parts it finished); ``loop_only``: the learning program and its no-update
    schedule only. ``workload``: the stress workload's overrides, or ``'paper'`` (with
    the field values ``sets`` on it)."""
    if workload == "paper":
        cfg = workload_config("paper", sets)
    else:
        cfg = workload_config("learning", workload)
    plant, _, fn = program(cfg, log="blocks")
    steps = batch * cfg.n_ticks * plant.n_substeps
    inputs, schedule = batch_inputs([cfg] * batch)
    never = schedule.replace(first_update_time=jnp.full_like(schedule.first_update_time, jnp.inf))
    row.update(batch=batch, sim_s=cfg.run.duration_s, env_steps=steps, n_updates=n_updates(cfg))
    if plant_only:
        pfn, pargs = _plant_inputs(cfg, batch)
        cp, rp, sp, _ = timed(pfn, *pargs, repeats=repeats)
        row["plant"] = {"compile_s": cp, "run_s": rp, "spread_s": sp, "env_steps_per_s": steps / rp}
        save()
        print(json.dumps(row), flush=True)
        return row
    c, r, s, compiled = timed(fn, inputs, schedule, repeats=repeats)
    row["learning"] = {"compile_s": c, "run_s": r, "spread_s": s, "env_steps_per_s": steps / r}
    save()
    r0, s0 = time_calls(compiled, inputs, never, repeats=repeats)  # same program, other schedule
    row["no_updates"] = {"run_s": r0, "spread_s": s0, "env_steps_per_s": steps / r0}
    save()
    if loop_only:
        print(json.dumps(row), flush=True)
        return row
    ufn, uargs = _update_inputs(cfg, batch)
    cu, ru, su, _ = timed(ufn, *uargs, repeats=repeats)
    row["update"] = {
        "compile_s": cu,
        "run_s": ru,
        "spread_s": su,
        "per_rollout_ms": ru / batch * 1e3,
    }
    save()
    pfn, pargs = _plant_inputs(cfg, batch)
    cp, rp, sp, _ = timed(pfn, *pargs, repeats=repeats)
    row["plant"] = {"compile_s": cp, "run_s": rp, "spread_s": sp, "env_steps_per_s": steps / rp}
    k = row["n_updates"]
    row["split"] = {
        "updates_s (learning - no_updates)": r - r0,
        f"updates_s (isolated x{k})": k * ru,
        "controller_and_buffer_s (no_updates - plant)": r0 - rp,
        "plant_s": rp,
    }
    save()
    if trace:
        try:
            row["profile"] = device_op_times(compiled, (inputs, schedule))
        except Exception as err:  # a profiler that cannot start leaves the timings
            row["profile"] = {"error": f"{type(err).__name__}: {err}"[:300]}
    save()
    print(json.dumps({k: v for k, v in row.items() if k != "profile"}), flush=True)
    return row


def markdown(result: dict) -> str:
    lines = [
        f"# Closed-loop profile — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}). Workload: "
        f"{result.get('scenario', 'baxter-exp2-ideal')} in "
        f"{result['workload']['duration_s']:g} s rollouts, with its slow updates.",
        "",
        "| batch | learning s | no-updates s | updates alone s | plant alone s | "
        "learning env-steps/s | plant env-steps/s |",
        "|---|---|---|---|---|---|---|",
    ]

    def cell(r, part, key, scale=1.0, fmt=".3f"):
        return format(scale * r[part][key], fmt) if part in r else "(not run)"

    for r in result["rows"]:
        if "batch" not in r:
            continue
        lines.append(
            f"| {r['batch']} | {cell(r, 'learning', 'run_s')} | {cell(r, 'no_updates', 'run_s')} | "
            f"{cell(r, 'update', 'run_s', r['n_updates'])} | {cell(r, 'plant', 'run_s')} | "
            f"{cell(r, 'learning', 'env_steps_per_s', fmt='.3g')} | "
            f"{cell(r, 'plant', 'env_steps_per_s', fmt='.3g')} |"
        )
    for r in result["rows"]:
        prof = r.get("profile")
        if not prof or "by_source" not in prof:
            continue
        lines += [
            "",
            f"Batch {r['batch']}: device time by JAX source ({prof['device_ms']:.0f} ms traced, "
            f"wall {prof['wall_s']:.2f} s)",
            "",
            "| source | ms | share |",
            "|---|---|---|",
        ]
        lines += [
            f"| `{x['source']}` | {x['ms']:.1f} | {x['share']:.1%} |"
            for x in prof["by_source"][:15]
        ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[256, 4096])
    ap.add_argument("--quick", action="store_true", help="5 s rollouts instead of 25 s")
    ap.add_argument(
        "--paper", action="store_true", help="the paper's workload (bench's first section)"
    )
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument(
        "--trace-batches", type=int, nargs="*", default=None, help="batches to trace (all)"
    )
    ap.add_argument(
        "--loop-only",
        action="store_true",
        help="time the learning program and its no-update schedule only (no update alone, "
        "no plant alone, no trace)",
    )
    ap.add_argument(
        "--plant-only", action="store_true", help="time the plant alone (fixed commands) only"
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="with --paper: a field of the workload changed (repeatable), "
        "e.g. update.precision=tensorfloat32",
    )
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    if args.set and not args.paper:
        ap.error("--set needs --paper")
    sets = dict(kv.split("=", 1) for kv in args.set)
    full_float32_by_default()  # as nacjax bench runs
    workload = QUICK_EXP2 if args.quick else SHORT_EXP2
    result = {
        **result_header("benchmarks/closed_loop_profile.py", argv),
        "scenario": "baxter-exp2" if args.paper else "baxter-exp2-ideal",
        "workload": {**PAPER_EXP2, **PAPER_UPDATE, **sets} if args.paper else dict(workload),
        "rows": [],
    }

    def save():
        write_result(args.out, "closed_loop_profile", result, markdown(result))

    for b in args.batches:
        trace = args.trace_batches is None or b in args.trace_batches
        row: dict = {}
        result["rows"].append(row)
        kind = "paper" if args.paper else workload
        profile_batch(
            b, kind, args.repeats, trace, row, save, args.loop_only, sets, args.plant_only
        )
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
