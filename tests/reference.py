"""Independent references for the plant tests: MuJoCo C stepping with NumPy friction.

Nothing here imports nacjax's stepping code: the MuJoCo C model is loaded from the
same MJCF, and events are applied the way the plant documents them (at the start of
each control tick).
"""

from __future__ import annotations

import mujoco
import numpy as np


def friction_np(qvel, b, fc, fs, vs, veps):
    """Stribeck friction, as defined in the paper's pendulum study (smooth sign)."""
    level = fc + (fs - fc) * np.exp(-((qvel / vs) ** 2))
    return -(b * qvel + level * np.tanh(qvel / veps))


def mujoco_c_rollout(
    path,
    commands,
    n_substeps,
    *,
    qpos0=None,
    payload_mass=0.0,
    payload_time=np.inf,
    payload_radius=0.03,
    friction_before=None,
    friction_after=None,
    switch_time=np.inf,
    stiffness_scale=1.0,
    model=None,
):
    """Roll MuJoCo C out under ``commands (T, n)``; return q, qd after each tick (float64).
    ``model``: an ``MjModel`` to step in place of the file's."""
    m = mujoco.MjModel.from_xml_path(str(path)) if model is None else model
    d = mujoco.MjData(m)
    if qpos0 is not None:
        d.qpos[:] = qpos0
    kp0 = m.actuator_gainprm[:, 0].copy() * stiffness_scale
    m.actuator_gainprm[:, 0] = kp0
    m.actuator_biasprm[:, 1] = -kp0
    pid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    qs, qds = [], []
    zero = (0.0, 0.0, 0.0, 1.0, 0.01)
    fb = friction_before or zero
    fa = friction_after or fb
    for k, u in enumerate(commands):
        t = k * n_substeps * m.opt.timestep
        if pid >= 0:
            mass = payload_mass if t >= payload_time else 0.0
            m.body_mass[pid] = mass
            m.body_inertia[pid] = 0.4 * mass * payload_radius**2
        f = fa if t >= switch_time else fb
        for _ in range(n_substeps):
            d.ctrl[:] = u
            d.qfrc_applied[:] = friction_np(d.qvel, *f)
            mujoco.mj_step(m, d)
        qs.append(d.qpos.copy())
        qds.append(d.qvel.copy())
    return np.array(qs), np.array(qds)


def sinusoid_commands(n_joints, n_ticks, dt, amplitude=0.3, seed=0, ranges=None):
    """A smooth multi-joint motor-position command inside the joint ranges."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_ticks)[:, None] * dt
    freq = rng.uniform(0.2, 0.8, n_joints)
    phase = rng.uniform(0, 2 * np.pi, n_joints)
    centre = (
        np.zeros(n_joints)
        if ranges is None
        else np.clip(0.0, ranges[:, 0] + 0.3, ranges[:, 1] - 0.3)
    )
    return centre + amplitude * np.sin(2 * np.pi * freq * t + phase)
