"""Each joint of a plant as the linear loop the sampled-loop analysis takes
(:class:`nacjax.adaptation.sampled.JointLoop`).

Per joint: the inertia it meets with the other links free (``1 / (M⁻¹)ᵢᵢ`` at the
model's ``qpos0``, armature included), the spring ``K``, the drive's servo time constant
and damping across the spring where the plant has a drive, else the damping to the ground
(the joint's own plus a position servo's ``K_d``: with the command on the spring at once,
the two act alike). The drive's latency and friction are left out.
"""

from __future__ import annotations

import mujoco
import numpy as np

from nacjax.adaptation.sampled import JointLoop


def joint_inertia(plant) -> np.ndarray:
    """``(n,)`` ``1 / (M⁻¹)ᵢᵢ`` at ``qpos0`` of the plant's file (static bodies fused)."""
    from nacjax.plants.model import load_mjmodel

    m = load_mjmodel(plant.path, keep=plant.payload_name)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dofs = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    return 1.0 / np.diag(np.linalg.inv(full))[dofs]


def joint_loops(plant) -> list[JointLoop]:
    """One :class:`JointLoop` per joint of ``plant`` (its default drive, if any)."""
    inertia = joint_inertia(plant)
    k = np.asarray(plant.stiffness, float)
    if plant.drive is not None:
        tau = np.asarray(plant.drive.servo_tau, float)
        c = np.asarray(plant.drive.spring_damping, float)
    else:
        tau = np.zeros_like(k)
        dofs = np.asarray(plant.model.jnt_dofadr)[np.asarray(plant.model.actuator_trnid)[:, 0]]
        c = np.asarray(plant.model.dof_damping, float)[dofs] + np.asarray(plant.servo_damping)
    zeta = c / (2.0 * np.sqrt(k * inertia))
    return [
        JointLoop(inertia=float(i), stiffness=float(s), damping_ratio=float(z), servo_tau=float(t))
        for i, s, z, t in zip(inertia, k, zeta, tau, strict=True)
    ]
