"""Stepping a plant: one control tick of MJX physics under a motor-position command.

``step(plant, variation, state, theta_m)`` holds ``θ_m`` (zero-order hold) over
``plant.n_substeps`` MJX steps. The stages, in a straight line:

1. ``model_at``: write the variation's fields for the current time into the model
   (spring stiffness, the reality gap's inertial parameters, payload mass and inertia
   once attached);
2. per substep: without a drive (``variation.drive is None``, eq. 1) ``ctrl = θ_m``;
   with one (:mod:`nacjax.plants.drive`) the drive turns ``θ_m`` into the motor
   position on the spring (``ctrl``) and adds its torques, its gravity feedforward
   from the arm's own bias force (:func:`drive_bias`: the payload is not in it);
   friction torque (before/after the switch) plus those into ``qfrc_applied``;
   ``mjx.step`` (in a batch of rollouts, without the joint-limit rows where no rollout
   is at a limit: :mod:`nacjax.plants.idle_limits`).

A plant with ``physics='c'`` hands stage 2 to MuJoCo C instead
(:mod:`nacjax.plants.mujoco_c`; its state's ``data`` is a
:class:`~nacjax.plants.mujoco_c.CData` with the same ``qpos`` and ``qvel``).

Events are evaluated at the start of each control tick: a payload or friction
switch at time ``t`` acts from the first tick that starts at or after ``t``.
Time is an integer count of physics steps, so long runs do not drift.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from nacjax._mjx import mjx, without_body_inertia
from nacjax.plants import idle_limits, inertial, mujoco_c
from nacjax.plants.drive import DriveState, drive_init, drive_substep, end_of_tick
from nacjax.plants.friction import friction_torque, select
from nacjax.plants.model import Plant
from nacjax.plants.variation import Variation, payload_at
from nacjax.precision import full_precision


@struct.dataclass
class PlantState:
    """State of one rollout.

    Attributes:
      data: the MJX data (``qpos``, ``qvel`` of shape ``(n,)``, …), or with
        ``plant.physics == 'c'`` MuJoCo C's state (:class:`~nacjax.plants.mujoco_c.CData`).
      tick: physics steps taken since reset (int32), so time = ``tick * timestep``.
      drive: the command path's state (setpoint, servo integral, motor position).
    """

    data: mjx.Data | mujoco_c.CData
    tick: jnp.ndarray
    drive: DriveState

    def time(self, plant: Plant) -> jnp.ndarray:
        return self.tick.astype(jnp.float32) * plant.timestep


@struct.dataclass
class Measurement:
    """What the controller sees: joint positions ``q`` (rad) and velocities ``qd`` (rad/s)."""

    q: jnp.ndarray
    qd: jnp.ndarray


def _check_vector(name: str, x, n: int) -> jnp.ndarray:
    x = jnp.asarray(x, dtype=jnp.float32)
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) for this plant, got {x.shape}")
    return x


@full_precision
def reset(plant: Plant, qpos=None, qvel=None) -> PlantState:
    """Initial state at time 0: joint positions/velocities (default zero), with the
    derived quantities (mass matrix, …) computed for that configuration."""
    n = plant.n_joints
    data = mjx.make_data(plant.model)
    q = jnp.zeros(n) if qpos is None else _check_vector("qpos", qpos, n)
    v = jnp.zeros(n) if qvel is None else _check_vector("qvel", qvel, n)
    if plant.physics == "c":
        return PlantState(data=mujoco_c.reset(plant, q, v), tick=jnp.int32(0), drive=drive_init(q))
    data = mjx.forward(plant.model, data.replace(qpos=q, qvel=v, ctrl=q))  # qM etc. valid at t = 0
    return PlantState(data=data, tick=jnp.int32(0), drive=drive_init(q))


def model_at(plant: Plant, variation: Variation, t) -> mjx.Model:
    """The MJX model with the variation's fields as they are at time ``t``."""
    m = plant.model
    kp = plant.stiffness * variation.stiffness_scale
    fields = {
        "actuator_gainprm": m.actuator_gainprm.at[:, 0].set(kp),
        "actuator_biasprm": m.actuator_biasprm.at[:, 1].set(-kp),
    }
    if variation.gap is not None:
        m = m.replace(**inertial.gapped_fields(m, variation.gap))
    if plant.payload_body >= 0:
        mass = payload_at(variation, t)
        inertia = 0.4 * mass * jnp.square(plant.payload_radius)  # solid sphere
        fields["body_mass"] = m.body_mass.at[plant.payload_body].set(mass)
        fields["body_inertia"] = m.body_inertia.at[plant.payload_body].set(jnp.full(3, inertia))
    return m.replace(**fields)


@full_precision
def step(plant: Plant, variation: Variation, state: PlantState, theta_m) -> PlantState:
    """Advance one control tick with motor positions ``theta_m`` (rad, shape ``(n,)``)."""
    theta_m = _check_vector("theta_m", theta_m, plant.n_joints)
    t = state.time(plant)
    if plant.physics == "c":
        data, ds = mujoco_c.step(plant, variation, state.data, state.drive, t, theta_m)
        return PlantState(
            data=data, tick=state.tick + plant.n_substeps, drive=end_of_tick(ds, theta_m)
        )
    m = model_at(plant, variation, t)
    friction = select(
        t >= variation.friction_switch_time, variation.friction_before, variation.friction_after
    )

    kp = plant.stiffness * variation.stiffness_scale
    drive = variation.drive
    # under a reality gap the feedforward's inertias are the nominal arm's, once a tick
    nominal = None if variation.gap is None else inertial.feedforward_parameters(plant)

    def substeps(mjx_step):
        """The tick's substeps with ``mjx_step(m, data, hit) -> (data, hit)``."""

        def substep(carry, j):
            data, ds, hit = carry
            tau_f = friction_torque(friction, data.qvel)
            if drive is None:  # eq. 1: the command on the spring at once
                data, hit = mjx_step(m, data.replace(ctrl=theta_m, qfrc_applied=tau_f), hit)
                return (data, ds, hit), None
            ds, motor, torque = drive_substep(
                drive, ds, theta_m, j, data.qpos, data.qvel, data.qfrc_bias, kp, plant.timestep
            )
            data = data.replace(ctrl=motor, qfrc_applied=tau_f + torque)
            stepped, hit = mjx_step(m, data, hit)
            bias = drive_bias(plant, m, stepped, data.qvel, nominal)
            return (stepped.replace(qfrc_bias=bias), ds, hit), None

        (data, ds, hit), _ = jax.lax.scan(
            substep,
            (state.data, state.drive, jnp.bool_(False)),
            jnp.arange(plant.n_substeps, dtype=jnp.int32),
        )
        return data, ds, hit

    data, ds = idle_limits.tick(m, substeps)
    return PlantState(data=data, tick=state.tick + plant.n_substeps, drive=end_of_tick(ds, theta_m))


def drive_bias(plant: Plant, m: mjx.Model, stepped: mjx.Data, qvel, nominal=None) -> jnp.ndarray:
    """The bias force the drive's feedforward knows, after a step: the arm's own at the
    state the step started from (velocity ``qvel``), its payload's share left out (the
    robot's model does not know what it carries).

    MuJoCo's recursive Newton-Euler pass again on the step's kinematics, the payload
    body's inertia zeroed; where the payload is massless, ``qfrc_bias`` itself. With a
    reality gap the pass takes ``nominal``, the nominal arm's inertias
    (:func:`~nacjax.plants.inertial.feedforward_parameters`): the robot's model is the
    nominal one.
    With a drive, the MJX data of a state holds this in ``qfrc_bias``, as
    :class:`~nacjax.plants.mujoco_c.CData` does in ``bias``.
    """
    if nominal is not None:
        return inertial.bias_with(m, stepped.replace(qvel=qvel), nominal)
    if plant.payload_body < 0:
        return stepped.qfrc_bias
    body = plant.payload_body
    arm = mjx.rne(m, without_body_inertia(stepped.replace(qvel=qvel), body)).qfrc_bias
    return jnp.where(m.body_mass[body] > 0, arm, stepped.qfrc_bias)


@full_precision
def mass_matrix(plant: Plant, variation: Variation, state: PlantState) -> jnp.ndarray:
    """The joint-space inertia ``M(θ)`` ``(n, n)`` of the state (MJX: the one its last
    substep computed)."""
    if plant.physics == "c":
        mujoco_c.check_gap(variation)
        return mujoco_c.mass_matrix(plant, variation, state.data, state.time(plant))
    return mjx.full_m(plant.model, state.data)


def observe(plant: Plant, variation: Variation, state: PlantState, key: jax.Array) -> Measurement:
    """Measured joint positions and velocities, with the variation's sensor noise."""
    kq, kd = jax.random.split(key)
    n = plant.n_joints
    q = state.data.qpos + variation.noise_std_q * jax.random.normal(kq, (n,))
    qd = state.data.qvel + variation.noise_std_qd * jax.random.normal(kd, (n,))
    return Measurement(q=q, qd=qd)


RECORD = ("after", "before")


def rollout(
    plant: Plant, variation: Variation, state: PlantState, theta_m_seq, record: str = "after"
) -> tuple[PlantState, Measurement]:
    """Open-loop rollout under a command sequence ``(T, n)``; returns the final state
    and the noise-free joint state of each tick (``q``, ``qd`` of shape ``(T, n)``):
    ``record='after'`` the state after the tick, ``'before'`` the state when its
    command is sent (what a controller measures; offline data records this)."""
    theta_m_seq = jnp.asarray(theta_m_seq, dtype=jnp.float32)
    if theta_m_seq.ndim != 2 or theta_m_seq.shape[1] != plant.n_joints:
        raise ValueError(
            f"theta_m_seq must have shape (T, {plant.n_joints}), got {theta_m_seq.shape}"
        )
    if record not in RECORD:
        raise ValueError(f"record must be one of {RECORD}, got {record!r}")

    def tick(s, u):
        new = step(plant, variation, s, u)
        seen = new if record == "after" else s
        return new, Measurement(q=seen.data.qpos, qd=seen.data.qvel)

    return jax.lax.scan(tick, state, theta_m_seq)
