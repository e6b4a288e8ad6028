"""Benchmark: what the MJX plant's own step costs, option by option.

The closed-loop profile (``benchmarks/closed_loop_profile.py``) puts the plant alone
below 1e7 env-steps/s at 4096 rollouts on an H200. This script times the plant alone
(Baxter, 5 s of a fixed motor-position command about the middle of every joint's
range, ±0.4 rad, as a tracking task stays inside them; the bench's payload and
friction draws) at each batch size, as shipped and with one MuJoCo option changed at a time,
so that each part of the step is measured by what removing it saves:

* ``shipped``: the ideal plant (eq. 1) as ``nacjax bench`` runs it (Newton solver,
  4 iterations, 8 line-search iterations, ``implicitfast``, joint limits on; the batch
  vmapped by ``vmap_rollouts`` skipping idle limit rows, so that a tick in which no
  rollout is at a limit is stepped without them: :mod:`nacjax.plants.idle_limits`;
  here on every backend);
* ``every-row``: the same with every limit row built and solved in every step (as
  before ``idle_limits``, and as the CPU runs by default);
* ``rethink``: the calibrated drive (servo, damping across the spring, gravity
  feedforward: a second recursive Newton-Euler pass per substep);
* ``cg``: the conjugate-gradient solver instead of Newton;
* ``iterations-1``: one solver iteration;
* ``no-limits``: joint limits off (no constraint rows, so no solver at all);
* ``euler``: the semi-implicit Euler integrator (no factorisation of ``M + h D``);
* ``default-precision``: the shipped plant traced with XLA's default float32 matrix
  products (TF32 on the GPU) instead of the full float32 that physics is traced with
  (``nacjax.precision.PHYSICS_PRECISION``); the same on the CPU.

Each variant's final joint positions are compared with the shipped plant's (largest
difference over the batch, rad), so a variant that would be a free speed-up shows
whether it changes the motion.

    python benchmarks/plant_variants.py --batches 4096 16384 32768

Writes ``<out>/<date>-<device>-plant_variants.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from nacjax import plants, precision
from nacjax._mjx import mjx
from nacjax.bench.timing import result_header, timed, write_result
from nacjax.plants.idle_limits import vmap_rollouts
from nacjax.plants.model import asset_path, load_mjmodel

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = (
    "shipped",
    "every-row",
    "rethink",
    "cg",
    "iterations-1",
    "no-limits",
    "euler",
    "default-precision",
)
TICKS = 500  # 5 s at 100 Hz


def _option(m: mujoco.MjModel, variant: str) -> mujoco.MjModel:
    if variant == "cg":
        m.opt.solver = mujoco.mjtSolver.mjSOL_CG
    elif variant == "iterations-1":
        m.opt.iterations = 1
    elif variant == "no-limits":
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    elif variant == "euler":
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    return m


def plant_for(variant: str):
    """The Baxter plant of ``variant`` (see the module docstring)."""
    if variant == "rethink":
        return plants.baxter(drive="rethink")
    plant = plants.baxter()
    if variant in ("shipped", "every-row", "default-precision"):
        return plant
    m = _option(load_mjmodel(asset_path("baxter_left_arm.xml")), variant)
    return plant.replace(model=mjx.put_model(m, device=jax.local_devices()[0]))


def _inputs(plant, batch: int, vmap=vmap_rollouts):
    t = np.linspace(0, 5, TICKS)
    rng = np.asarray(plant.joint_range)
    centre = np.where(np.isfinite(rng).all(1), rng.mean(1), 0.0)  # inside every range
    cmd = jnp.asarray(centre + 0.4 * np.sin(2 * np.pi * 0.4 * t)[:, None], jnp.float32)
    variation, _ = plants.randomize(plant, jax.random.PRNGKey(0), batch)
    state = plants.reset(plant, jnp.asarray(centre, jnp.float32))

    def one(v, s, u):
        s, _ = plants.rollout(plant, v, s, u)
        return s.data.qpos

    return jax.jit(vmap(one, in_axes=(0, None, None))), (variation, state, cmd)


def measure(variant: str, batch: int, repeats: int) -> tuple[dict, np.ndarray]:
    plant = plant_for(variant)
    shipped = precision.PHYSICS_PRECISION
    precision.PHYSICS_PRECISION = "default" if variant == "default-precision" else shipped
    try:  # read while tracing
        vmap = functools.partial(vmap_rollouts, skip_idle_limits=variant != "every-row")
        fn, args = _inputs(plant, batch, vmap)
        c, r, s, compiled = timed(fn, *args, repeats=repeats)
    finally:
        precision.PHYSICS_PRECISION = shipped
    q = np.asarray(compiled(*args))
    steps = batch * TICKS * plant.n_substeps
    row = {"variant": variant, "batch": batch, "compile_s": c, "run_s": r, "spread_s": s}
    row["env_steps_per_s"] = steps / r
    return row, q


def markdown(result: dict) -> str:
    lines = [
        f"# Plant alone, option by option — {result['device']} — {result['date']}",
        "",
        f"Command: `{result['command']}` (jax {result['jax']}, mujoco {result['mujoco']}). "
        f"Baxter, {TICKS} control ticks of 10 physics steps, the command ±0.4 rad about "
        "the middle of every joint's range, the bench's payload and friction draws; env-steps/s counts physics steps. 'max |Δq|' is the largest "
        "final joint-position difference from the shipped plant over the batch. "
        "'shipped' skips idle limit rows here on every backend (`skip_idle_limits=True`; "
        "the CPU's default builds every row, as 'every-row').",
        "",
        "| batch | variant | compile s | run s | env-steps/s | vs shipped | max abs dq rad |",
        "|---|---|---|---|---|---|---|",
    ]
    base = {r["batch"]: r["run_s"] for r in result["rows"] if r["variant"] == "shipped"}
    for r in result["rows"]:
        ratio = base.get(r["batch"], float("nan")) / r["run_s"]
        lines.append(
            f"| {r['batch']} | {r['variant']} | {r['compile_s']:.1f} | {r['run_s']:.3f} | "
            f"{r['env_steps_per_s']:.3g} | {ratio:.2f}× | {r.get('max_dq', float('nan')):.2e} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[4096, 16384])
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    result = {
        **result_header("benchmarks/plant_variants.py", argv),
        "mujoco": mujoco.__version__,
        "rows": [],
    }
    variants = ["shipped", *[v for v in args.variants if v != "shipped"]]
    for batch in args.batches:
        q0 = None
        for variant in variants:
            row, q = measure(variant, batch, args.repeats)
            if q0 is None:
                q0 = q
            row["max_dq"] = float(np.max(np.abs(q - q0)))
            result["rows"].append(row)
            print(row, flush=True)
            write_result(args.out, "plant_variants", result, markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
