"""Benchmark: the series-elastic drive on both physics paths, open loop.

Baxter at 500 Hz with a payload attached at 0.5 s, 1.5 s of smooth commands, once
with the calibrated drive (``assets/baxter_drive.json``) and once with every stage of
the drive on; MJX (float32) against the compiled MuJoCo C tick (float64 physics).
The largest difference of the joint positions, against the joints' range of motion.

    python studies/cpu_programs/drive_paths.py --out studies/cpu_programs/records/DATE-cpu-2core-drive_paths.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import nacjax
from nacjax import plants
from nacjax.bench.timing import result_header

ALL_STAGES = dict(
    rate_limit=2.0,
    latency_steps=1,
    servo_tau=0.01,
    servo_ki=3.0,
    gravity_ff=1.0,
    spring_damping=0.5,
    viscous=0.3,
    coulomb=0.2,
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=750)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    base = plants.baxter(drive="rethink", control_dt=0.002)
    rng = np.random.default_rng(0)
    t = np.arange(args.ticks)[:, None] * 0.002
    u = (0.4 * np.sin(rng.uniform(1, 3, 7) * t + rng.uniform(0, 1, 7))).astype(np.float32)
    rows = {}
    for name, dv in (("calibrated", base.drive), ("every stage", plants.drive(7, **ALL_STAGES))):
        q = {}
        for physics in ("c", "mjx"):
            plant = plants.with_physics(base, physics)
            var = plants.nominal(plant, drive=dv, payload_mass=1.0, payload_time=0.5)
            run = nacjax.jit(
                lambda u, p=plant, v=var: plants.rollout(p, v, plants.reset(p, u[0]), u)[1]
            )
            q[physics] = np.asarray(run(jnp.asarray(u)).q)
        diff = np.abs(q["c"] - q["mjx"])
        rows[name] = {
            "max_abs_q_difference_rad": float(diff.max()),
            "range_of_q_rad": float(np.ptp(q["c"])),
        }
        print(name, rows[name], flush=True)
    out = {
        **result_header("studies/cpu_programs/drive_paths.py", argv),
        "ticks": args.ticks,
        "all_stages": ALL_STAGES,
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
