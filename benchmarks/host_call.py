"""Benchmark: the cost of one call to the host from inside a compiled ``lax.scan``.

``jax.pure_callback`` against ``nacjax._host.host_call`` (the same emitter without
``pure_callback``'s ``device_put`` of every argument), on a trivial function of
one array of MuJoCo-C-state size, and the MuJoCo C tick of Baxter at 500 Hz (two
physics substeps) by ``host_call`` against the same tick called from Python in a
loop (what the call itself adds), the same tick by the compiled handler of
:mod:`nacjax.plants.mj_tick` (no call back into Python), and one ``mj_step`` of the same model alone (the
physics the tick has to pay). Medians over repeats of a scan of ``--ticks``
calls, compile apart.

    python benchmarks/host_call.py --out benchmarks/results/DATE-cpu-2core-host_call.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import nacjax
from nacjax import plants
from nacjax._host import host_call
from nacjax.bench.timing import result_header


def _median_per_call(fn, x, ticks, repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(x))
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(x))
        runs.append((time.perf_counter() - t0) / ticks)
    return compile_s, float(np.median(runs)), float(np.ptp(runs))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    ticks = args.ticks

    def plus_one(x):
        return (np.asarray(x) + np.uint32(1),)

    x = jnp.zeros(30 + 18, jnp.uint32)  # Baxter's state words plus qpos, qvel
    shape = (jax.ShapeDtypeStruct(x.shape, x.dtype),)

    def scan_of(call):
        def body(c, _):
            return call(c), None

        return nacjax.jit(lambda c: jax.lax.scan(body, c, None, length=ticks)[0])

    rows = {}
    for name, call in (
        ("pure_callback", lambda c: jax.pure_callback(plus_one, shape, c)[0]),
        ("host_call", lambda c: host_call(plus_one, shape, c)[0]),
        ("no call (c + 1 in XLA)", lambda c: c + jnp.uint32(1)),
    ):
        c, r, spread = _median_per_call(scan_of(call), x, ticks, args.repeats)
        rows[name] = {"compile_s": c, "us_per_call": r * 1e6, "spread_us": spread * 1e6}
        print(name, rows[name], flush=True)

    # the MuJoCo C tick: inside the scan, and the same host function from Python
    plant = plants.with_physics(plants.baxter(control_dt=0.002), "c")
    var = plants.nominal(plant)
    u = jnp.zeros((ticks, 7), jnp.float32)
    s0 = plants.reset(plant, jnp.zeros(7))
    for name, how in (("compiled handler", "ffi"), ("host call", "python")):
        os.environ["NACJAX_C_TICK"] = how  # read when the program is traced
        run = nacjax.jit(lambda s: plants.rollout(plant, var, s, u)[0].data.bits)
        c, r, spread = _median_per_call(run, s0, ticks, args.repeats)
        row = f"mujoco-c tick in a scan ({name})"
        rows[row] = {"compile_s": c, "us_per_call": r * 1e6, "spread_us": spread * 1e6}
        print(row, rows[row], flush=True)
    os.environ.pop("NACJAX_C_TICK")

    from nacjax.plants import mujoco_c, mujoco_host

    words = np.asarray(
        jnp.concatenate(
            [
                s0.data.bits,
                mujoco_c._words(
                    jnp.concatenate(
                        [
                            u[0],
                            plant.stiffness,
                            jnp.zeros(4),
                            plant.model.dof_damping,
                            jnp.zeros(21),
                            jnp.ones(14),
                        ]
                    )
                ),
            ]
        )
    )
    args_ = (plant.path, plant.payload_name, plant.payload_body, plant.n_substeps, words)
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(ticks):
            mujoco_host.tick_host(*args_)
        runs.append((time.perf_counter() - t0) / ticks)
    rows["mujoco-c tick from python"] = {"us_per_call": float(np.median(runs)) * 1e6}
    print("mujoco-c tick from python", rows["mujoco-c tick from python"], flush=True)

    # the physics of one substep alone, on the same model: what the tick costs at least
    import mujoco

    m = plants.load_mjmodel(plant.path, keep=plant.payload_name)
    d = mujoco.MjData(m)
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(ticks):
            mujoco.mj_step(m, d)
        runs.append((time.perf_counter() - t0) / ticks)
    rows["mj_step alone (one substep)"] = {"us_per_call": float(np.median(runs)) * 1e6}
    print("mj_step alone", rows["mj_step alone (one substep)"], flush=True)

    out = {
        **result_header("benchmarks/host_call.py", argv),
        "cpu_count": os.cpu_count(),
        "ticks": ticks,
        "repeats": args.repeats,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
