"""A model's driven joints: where their coordinates are, and each joint as a linear loop.

Every joint of a plant is a hinge or slide driven by one ``<position>`` actuator
(:func:`~nacjax.plants.model.check_flexible_joint_model`); :func:`actuated_dofs` and
:func:`actuated_qpos` take a MuJoCo or an MJX model and give the joints in actuator
order.

:func:`joint_loops` takes each joint as the linear loop the sampled-loop analysis
(:mod:`nacjax.adaptation.sampled`) takes, a :class:`JointLoop`: the inertia it meets
with the other links free (``1 / (M⁻¹)ᵢᵢ`` at the model's ``qpos0``, armature
included), the spring ``K``, the drive's servo time constant and damping across the
spring where the plant has a drive, else the damping to the ground (the joint's own plus
a position servo's ``K_d``: with the command on the spring at once, the two act alike).
The drive's latency and friction are left out.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class JointLoop:
    """One joint's linearised plant (SI units): link ``inertia`` (kg m²), spring
    ``stiffness`` (N m/rad), ``damping_ratio`` of the spring mode (the damping across
    the spring, ``c = 2 ζ √(K I)``), motor ``servo_tau`` (s; 0: the command on the
    spring at once). The loop :mod:`nacjax.adaptation.sampled` analyses."""

    inertia: float
    stiffness: float
    damping_ratio: float = 0.0
    servo_tau: float = 0.0

    def __post_init__(self):
        if not (self.inertia > 0 and self.stiffness > 0):
            raise ValueError("JointLoop needs inertia > 0 and stiffness > 0")
        if self.damping_ratio < 0 or self.servo_tau < 0:
            raise ValueError("JointLoop needs damping_ratio >= 0 and servo_tau >= 0")

    @property
    def mode(self) -> float:
        """The spring mode ``√(K/I)``, rad/s."""
        return float(np.sqrt(self.stiffness / self.inertia))

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of ``ẋ = A x + B u``, ``x = (θ, θ̇[, m])``."""
        w2 = self.stiffness / self.inertia
        c = 2.0 * self.damping_ratio * self.mode  # c / I
        if self.servo_tau == 0:
            return np.array([[0.0, 1.0], [-w2, -c]]), np.array([0.0, w2])
        t = self.servo_tau
        # I θ̈ = K (m − θ) + c I (ṁ − θ̇),  τ ṁ = u − m
        a = np.array([[0.0, 1.0, 0.0], [-w2, -c, w2 - c / t], [0.0, 0.0, -1.0 / t]])
        return a, np.array([0.0, c / t, 1.0 / t])


def actuated_joints(model) -> np.ndarray:
    """``(n,)`` the joint id each actuator drives, in actuator order."""
    return np.asarray(model.actuator_trnid)[:, 0]


def actuated_dofs(model) -> np.ndarray:
    """``(n,)`` the degree of freedom (index into ``qvel``, ``dof_*``) of each driven
    joint, in actuator order."""
    return np.asarray(model.jnt_dofadr)[actuated_joints(model)]


def actuated_qpos(model) -> np.ndarray:
    """``(n,)`` the position coordinate (index into ``qpos``) of each driven joint, in
    actuator order."""
    return np.asarray(model.jnt_qposadr)[actuated_joints(model)]


def joint_inertia(plant) -> np.ndarray:
    """``(n,)`` the inertia each joint meets with the other links free, ``1 / (M⁻¹)ᵢᵢ``
    at ``qpos0`` of the plant's file (static bodies fused), armature included."""
    from nacjax.plants.model import load_mjmodel

    m = load_mjmodel(plant.path, keep=plant.payload_name)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return 1.0 / np.diag(np.linalg.inv(full))[actuated_dofs(m)]


def joint_loops(plant) -> list[JointLoop]:
    """One :class:`JointLoop` per joint of ``plant`` (its default drive, if any)."""
    inertia = joint_inertia(plant)
    k = np.asarray(plant.stiffness, float)
    if plant.drive is not None:
        tau = np.asarray(plant.drive.servo_tau, float)
        c = np.asarray(plant.drive.spring_damping, float)
    else:
        tau = np.zeros_like(k)
        dofs = actuated_dofs(plant.model)
        c = np.asarray(plant.model.dof_damping, float)[dofs] + np.asarray(plant.servo_damping)
    zeta = c / (2.0 * np.sqrt(k * inertia))
    return [
        JointLoop(inertia=float(i), stiffness=float(s), damping_ratio=float(z), servo_tau=float(t))
        for i, s, z, t in zip(inertia, k, zeta, tau, strict=True)
    ]
