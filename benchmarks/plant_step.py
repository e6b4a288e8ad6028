"""Benchmark: stepping the MJX plants, against MuJoCo C on the same machine.

Measures, for the Baxter arm and the pendulum, the env-steps/s and µs per physics
step of nacjax's plant rollout (compile time reported apart, ``block_until_ready``,
median over repeats) for several batch sizes and two loop shapes:

* ``nested``: the library's shape, a scan over control ticks with the physics
  substeps (zero-order hold) in an inner scan, friction and payload applied;
* ``flat``: one scan over raw ``mjx.step`` calls (no friction, no events), the
  floor of what MJX itself costs.

Baselines in the same run: MuJoCo C ``mj_step`` in a Python loop (one rollout) and
``mujoco.rollout`` on all cores (a batch). On the CPU the nested shape is also run
in a subprocess with the XLA:CPU fusion emitters left on (``--no-fix`` rows), to
record what the workaround in ``nacjax/_xla.py`` buys.

    python benchmarks/plant_step.py                 # this machine's defaults
    python benchmarks/plant_step.py --batches 1 16 256 4096 16384 --ticks 100

Writes ``benchmarks/results/<date>-<device>-plant_step.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

import nacjax  # noqa: E402  (XLA:CPU workaround before JAX starts)
from nacjax import plants
from nacjax._mjx import mjx
from nacjax.bench.timing import device_name, timed

ROOT = Path(__file__).resolve().parents[1]


def bench_nacjax(plant, batch, ticks, shape, repeats):
    n = plant.n_joints
    rng = np.random.default_rng(0)
    cmd = jnp.asarray(0.2 * np.sin(np.linspace(0, 6, ticks))[:, None] * np.ones(n), jnp.float32)
    variation, _ = plants.randomize(plant, jax.random.PRNGKey(0), batch)
    variation = variation.replace(payload_time=jnp.full((batch,), ticks * plant.control_dt / 2))
    state = plants.reset(plant, jnp.asarray(rng.uniform(-0.1, 0.1, n), jnp.float32))
    if shape == "nested":

        def one(v, s, u):
            s, meas = plants.rollout(plant, v, s, u)
            return meas.q[-1]
    else:
        model = plant.model

        def one(v, s, u):
            u_fine = jnp.repeat(u, plant.n_substeps, axis=0)

            def body(d, ui):
                return mjx.step(model, d.replace(ctrl=ui)), None

            # a per-rollout start, so that vmap really batches the physics (a
            # rollout that ignored its batched input would be computed once)
            d0 = s.data.replace(qpos=s.data.qpos + 0.01 * (v.stiffness_scale - 1.0))
            d, _ = jax.lax.scan(body, d0, u_fine)
            return d.qpos

    fn = nacjax.jit(jax.vmap(one, in_axes=(0, None, None)))
    c, r, spread, _ = timed(fn, variation, state, cmd, repeats=repeats)
    steps = batch * ticks * plant.n_substeps
    return {
        "impl": f"nacjax-{shape}",
        "batch": batch,
        "physics_steps": ticks * plant.n_substeps,
        "compile_s": round(c, 3),
        "run_s": r,
        "spread_s": spread,
        "env_steps_per_s": steps / r,
        "us_per_env_step": r / steps * 1e6,
        "sim_s_per_wall_s": batch * ticks * plant.control_dt / r,
    }


def bench_mujoco_c(plant, batch, ticks, repeats):
    m = plants.load_mjmodel(plant.path)  # the model MJX runs (static bodies fused)
    nstep = ticks * plant.n_substeps
    ctrl = 0.2 * np.sin(np.linspace(0, 6, nstep))[:, None] * np.ones(m.nu)
    rows = []
    if batch == 1:
        d = mujoco.MjData(m)
        runs = []
        for _ in range(repeats):
            mujoco.mj_resetData(m, d)
            t = time.perf_counter()
            for k in range(nstep):
                d.ctrl[:] = ctrl[k]
                mujoco.mj_step(m, d)
            runs.append(time.perf_counter() - t)
        r = float(np.median(runs))
        rows.append(
            {
                "impl": "mujoco-c-loop",
                "batch": 1,
                "physics_steps": nstep,
                "run_s": r,
                "env_steps_per_s": nstep / r,
                "us_per_env_step": r / nstep * 1e6,
                "sim_s_per_wall_s": ticks * plant.control_dt / r,
            }
        )
    nthread = os.cpu_count()
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    d0 = mujoco.MjData(m)
    state0 = np.zeros(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d0, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    init = np.tile(state0, (batch, 1))
    ctrl_b = np.tile(ctrl[None], (batch, 1, 1))
    mj_rollout.rollout(m, datas, init, ctrl_b, persistent_pool=True)
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        mj_rollout.rollout(m, datas, init, ctrl_b, persistent_pool=True)
        runs.append(time.perf_counter() - t)
    r = float(np.median(runs))
    rows.append(
        {
            "impl": f"mujoco-c-rollout-{nthread}threads",
            "batch": batch,
            "physics_steps": nstep,
            "run_s": r,
            "env_steps_per_s": batch * nstep / r,
            "us_per_env_step": r / (batch * nstep) * 1e6,
            "sim_s_per_wall_s": batch * ticks * plant.control_dt / r,
        }
    )
    return rows


def no_fix_rows(args) -> list[dict]:
    """Re-run a small CPU case in a child process with the fusion emitters on."""
    env = dict(os.environ, NACJAX_CPU_FUSION_EMITTERS="1")
    env["XLA_FLAGS"] = " ".join(
        f for f in env.get("XLA_FLAGS", "").split() if "fusion_emitters" not in f
    )
    cmd = [
        sys.executable,
        __file__,
        "--child-no-fix",
        "--ticks",
        str(args.no_fix_ticks),
        "--batches",
        *map(str, args.no_fix_batches),
        "--repeats",
        "1",
    ]
    try:
        out = subprocess.run(
            cmd, env=env, capture_output=True, text=True, timeout=args.no_fix_timeout
        )
    except subprocess.TimeoutExpired:
        return [
            {
                "impl": "nacjax-nested-no-fix",
                "plant": "baxter",
                "note": f"did not finish in {args.no_fix_timeout} s",
            }
        ]
    for line in out.stdout.splitlines():
        if line.startswith("ROWS "):
            return json.loads(line[5:])
    return [{"impl": "nacjax-nested-no-fix", "note": "child failed: " + out.stderr[-500:]}]


def markdown(result) -> str:
    lines = [
        f"# Plant stepping — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}`",
        "",
        "| plant | impl | batch | physics steps | compile s | run s | µs/env-step | env-steps/s | sim-s/wall-s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        if "run_s" not in r:
            lines.append(
                f"| {r.get('plant', '')} | {r['impl']} | | | | | {r.get('note', '')} | | |"
            )
            continue
        lines.append(
            f"| {r['plant']} | {r['impl']} | {r['batch']} | {r['physics_steps']} | {r.get('compile_s', '')} | "
            f"{r['run_s']:.4f} | {r['us_per_env_step']:.2f} | {r['env_steps_per_s']:.3g} | {r['sim_s_per_wall_s']:.3g} |"
        )
    if result.get("ratios"):
        lines += [
            "",
            "Ratios (env-steps/s, nacjax nested at its fastest batch over each MuJoCo C baseline):",
            "",
        ]
        for k, v in result["ratios"].items():
            lines.append(f"- {k}: {v:.3g}")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    on_cpu = jax.default_backend() == "cpu"
    ap.add_argument(
        "--batches",
        type=int,
        nargs="+",
        default=[1, 16, 64, 256] if on_cpu else [1, 16, 256, 1024, 4096, 16384],
    )
    ap.add_argument(
        "--ticks",
        type=int,
        default=50,
        help="control ticks per rollout (10 physics steps each on Baxter)",
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plants", nargs="+", default=["baxter", "pendulum"])
    ap.add_argument("--shapes", nargs="+", default=["nested", "flat"], choices=["nested", "flat"])
    ap.add_argument("--no-fix-batches", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--no-fix-ticks", type=int, default=5)
    ap.add_argument("--no-fix-timeout", type=float, default=900)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--child-no-fix", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.child_no_fix:
        plant = plants.baxter()
        rows = []
        for b in args.batches:
            r = bench_nacjax(plant, b, args.ticks, "nested", 1)
            r.update(plant="baxter", impl="nacjax-nested-no-fix")
            rows.append(r)
        print("ROWS " + json.dumps(rows))
        return 0

    rows = []
    for name in args.plants:
        plant = getattr(plants, name)()
        for shape in args.shapes:
            for b in args.batches:
                r = bench_nacjax(plant, b, args.ticks, shape, args.repeats)
                r["plant"] = name
                rows.append(r)
                print(
                    f"{name:9s} {r['impl']:14s} batch {b:6d}: {r['us_per_env_step']:9.2f} us/env-step "
                    f"(compile {r['compile_s']:.1f} s)",
                    flush=True,
                )
        for b in (1, max(args.batches)):
            for r in bench_mujoco_c(plant, b, args.ticks, args.repeats):
                r["plant"] = name
                rows.append(r)
                print(
                    f"{name:9s} {r['impl']:14s} batch {r['batch']:6d}: {r['us_per_env_step']:9.2f} us/env-step",
                    flush=True,
                )
    if on_cpu:
        for r in no_fix_rows(args):
            rows.append(r)
            print("no-fix:", r, flush=True)

    ratios = {}
    for name in args.plants:
        ours = [
            r
            for r in rows
            if r.get("plant") == name and r["impl"] == "nacjax-nested" and "run_s" in r
        ]
        best = max(ours, key=lambda r: r["env_steps_per_s"])
        for r in rows:
            if r.get("plant") == name and r["impl"].startswith("mujoco-c") and "run_s" in r:
                ratios[f"{name}: nacjax-nested@{best['batch']} / {r['impl']}@{r['batch']}"] = (
                    best["env_steps_per_s"] / r["env_steps_per_s"]
                )
    today = dt.date.today().isoformat()
    result = {
        "date": today,
        "device": device_name(),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "command": "python "
        + " ".join([Path(sys.argv[0]).as_posix().split(str(ROOT) + "/")[-1], *sys.argv[1:]]),
        "rows": rows,
        "ratios": ratios,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"{today}-{result['device']}-plant_step"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    stem.with_suffix(".md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
