"""The accuracy numbers quoted in docs/benchmarks.md, measured in one run.

* MJX against MuJoCo C on Baxter (1.5 s multi-joint sinusoid, float32 vs float64);
* the MJX pendulum against scipy RK45 of the paper's eq. (1), per friction model;
* Baxter's 1 ms step against a 10x finer step on a smooth 0.5 Hz command;
* the Lyapunov value along the closed loop with the pendulum's true regressor:
  largest rise in one tick, relative to V(0).

The references are the test suite's (``tests/reference.py``, ``tests/test_pendulum_ode.py``),
so the tests folder goes on the module path:

    PYTHONPATH=tests python studies/integration_accuracy/accuracy.py
"""

from __future__ import annotations

import datetime as dt
import json
import os
import sys
from pathlib import Path

import jax.numpy as jnp
import mujoco
import numpy as np

import nacjax
from nacjax import demo, plants

try:
    import test_pendulum_ode as ode
    from reference import mujoco_c_rollout, sinusoid_commands
except ImportError:
    sys.exit("accuracy.py needs the test suite's references: PYTHONPATH=tests python " + __file__)


def main() -> int:
    out: dict = {}
    b = plants.baxter()
    cmd = sinusoid_commands(
        7, 150, b.control_dt, amplitude=0.4, seed=3, ranges=np.asarray(b.joint_range)
    )
    run = nacjax.jit(lambda v, s, u: plants.rollout(b, v, s, u))
    _, meas = run(plants.nominal(b), plants.reset(b, cmd[0]), jnp.asarray(cmd))
    q_ref, qd_ref = mujoco_c_rollout(b.path, cmd, b.n_substeps, qpos0=cmd[0])
    out["mjx_vs_mujoco_c_baxter"] = {
        "max_q_error_rad": float(np.abs(np.asarray(meas.q) - q_ref).max()),
        "max_qd_error_rad_s": float(np.abs(np.asarray(meas.qd) - qd_ref).max()),
    }

    p = plants.pendulum()
    prun = nacjax.jit(lambda v, s, u: plants.rollout(p, v, s, u))
    pc = ode._commands(200, p.control_dt)
    out["pendulum_vs_rk45_max_error_rad"] = {
        name: float(
            np.abs(ode._mjx(p, prun, pc, f) - ode.ode_reference(pc, p.control_dt, f)[:, 0]).max()
        )
        for name, f in ode.FRICTIONS.items()
    }

    def response(timestep):
        m = mujoco.MjModel.from_xml_path(b.path)
        m.opt.timestep = timestep
        d = mujoco.MjData(m)
        rows = []
        for k in range(round(2.0 / timestep)):
            d.ctrl[:] = 0.3 * np.sin(2 * np.pi * 0.5 * k * timestep)
            mujoco.mj_step(m, d)
            if k % round(0.01 / timestep) == 0:
                rows.append(d.qpos.copy())
        return np.array(rows)

    step = mujoco.MjModel.from_xml_path(b.path).opt.timestep
    out["baxter_timestep_error_rad"] = {
        "vs_10x_finer": float(np.abs(response(step) - response(step / 10)).max())
    }

    _, log = demo.pendulum_demo()
    V = np.asarray(log.V)[0]
    out["lyapunov_pendulum_true_regressor"] = {
        "V0": float(V[0]),
        "V_end": float(V[-1]),
        "max_rise_per_tick_over_V0": float(np.max(np.diff(V)) / V[0]),
    }

    today = dt.date.today().isoformat()
    device = f"cpu-{os.cpu_count()}core"
    result = {
        "date": today,
        "device": device,
        "command": "python studies/integration_accuracy/accuracy.py",
        **out,
    }
    stem = Path(__file__).resolve().parent / "records" / f"{today}-{device}-accuracy"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
