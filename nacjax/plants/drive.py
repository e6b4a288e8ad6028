"""The series-elastic drive between a position command and the spring.

The paper's model (eq. 1) puts the commanded motor position ``θ_m`` on the spring
at once. A real drive does not: on Baxter the command passes the real-time loop
(a rate limit in POSITION_MODE, about a millisecond of latency) to a motor servo
with integral action and gravity compensation, and the spring acts on the *motor*
position that servo reaches (Rethink SDK: ``baxter_interface/limb.py``,
``JointCommand.msg``, "Arm Control Modes", "Gravity Compensation"). A
:class:`Drive` models that path, each part optional, every parameter traced
(batchable in a sweep, differentiable):

per physics step ``dt``, with ``u`` the command of the current tick (the previous
tick's for the first ``latency_steps`` steps),

1. setpoint ``p ← p + clip(u − p, −r dt, r dt)`` (``r = rate_limit``; ``inf``: ``p = u``);
2. integral ``I ← I + k_i dt (p − θ)`` (``servo_ki``, 1/s; 0: none);
3. target ``p + I + g b(θ, θ̇) / K`` (``gravity_ff = g``; ``b`` MuJoCo's bias force,
   gravity and Coriolis, of the arm without its payload, as a robot's own model knows
   it: ``plants.step.drive_bias``; at the state the previous physics step started from);
4. motor ``m ← m + (1 − e^{−dt/τ}) (target − m)`` (``servo_tau = τ``; 0: ``m`` = target);
5. the spring gets ``m`` (``ctrl = m``), plus the torque ``c (ṁ − θ̇)`` of damping across
   the spring (``spring_damping = c``) and the joint's own losses (``losses``: viscous
   and Coulomb friction, the drive's, on top of any scenario friction).

A plant or variation without a drive (``drive=None``, the default of every plant
but ``baxter(drive='rethink')``) is eq. 1 and steps exactly as before the drive
existed; :func:`ideal_drive` (a :class:`Drive` with every stage off) is the same
equations through the drive's code, equal to it up to float32 rounding, for
sweeps that start from the ideal plant. What Rethink does not publish (servo bandwidth, integral gain, damping,
friction) are parameters to identify; ``assets/baxter_drive.json`` holds the values
fitted to the paper's PD baseline (``scripts/calibrate_baxter.py``; the alternative fits in
``assets/baxter_drive_*.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.plants.friction import FrictionParams, friction_torque, viscous_coulomb


@struct.dataclass
class Drive:
    """Parameters of the command path, per joint ``(n,)`` unless said (SI units).

    Attributes:
      rate_limit: largest setpoint speed, rad/s (``inf``: none).
      latency_steps: int32 scalar, physics steps by which a command arrives late
        (``0 .. n_substeps``).
      servo_tau: motor servo time constant, s (0: the motor is at its target at once).
      servo_ki: integral gain of the servo on ``setpoint − θ``, 1/s (0: none).
      gravity_ff: scalar weight of the bias-force feedforward (0: none, 1: full).
      spring_damping: damping across the spring, N·m·s/rad.
      losses: the joint's own viscous and Coulomb friction.
    """

    rate_limit: jnp.ndarray
    latency_steps: jnp.ndarray
    servo_tau: jnp.ndarray
    servo_ki: jnp.ndarray
    gravity_ff: jnp.ndarray
    spring_damping: jnp.ndarray
    losses: FrictionParams


@struct.dataclass
class DriveState:
    """Per rollout: ``setpoint``, ``integral``, ``motor`` positions and the previous
    tick's ``command``, each ``(n,)``, rad."""

    setpoint: jnp.ndarray
    integral: jnp.ndarray
    motor: jnp.ndarray
    command: jnp.ndarray


FIELDS = (
    "rate_limit",
    "latency_steps",
    "servo_tau",
    "servo_ki",
    "gravity_ff",
    "spring_damping",
    "viscous",
    "coulomb",
)


def _vector(name: str, value, n: int, minimum: float = 0.0, allow_inf: bool = False):
    arr = np.asarray(value, dtype=np.float32)
    if arr.ndim == 0:
        arr = np.full((n,), arr, dtype=np.float32)
    if arr.shape != (n,):
        raise ValueError(f"drive {name} must be a scalar or have shape ({n},), got {arr.shape}")
    ok = np.isfinite(arr) | (allow_inf & (arr == np.inf))
    if not np.all(ok) or np.any(arr < minimum):
        raise ValueError(f"drive {name} must be finite and >= {minimum}, got {arr.tolist()}")
    return jnp.asarray(arr)


def drive(
    n: int,
    rate_limit=np.inf,
    latency_steps: int = 0,
    servo_tau=0.0,
    servo_ki=0.0,
    gravity_ff: float = 0.0,
    spring_damping=0.0,
    viscous=0.0,
    coulomb=0.0,
) -> Drive:
    """A validated :class:`Drive` for ``n`` joints (scalars broadcast; defaults: ideal)."""
    lat = int(latency_steps)
    if lat != latency_steps or lat < 0:
        raise ValueError(f"drive latency_steps must be an integer >= 0, got {latency_steps}")
    g = float(gravity_ff)
    if not np.isfinite(g):
        raise ValueError(f"drive gravity_ff must be finite, got {gravity_ff}")
    return Drive(
        rate_limit=_vector("rate_limit", rate_limit, n, allow_inf=True),
        latency_steps=jnp.int32(lat),
        servo_tau=_vector("servo_tau", servo_tau, n),
        servo_ki=_vector("servo_ki", servo_ki, n),
        gravity_ff=jnp.float32(g),
        spring_damping=_vector("spring_damping", spring_damping, n),
        losses=viscous_coulomb(n, viscous, coulomb),
    )


def ideal_drive(n: int) -> Drive:
    """Every stage off: eq. 1 through the drive's code (``None`` is eq. 1 without it)."""
    return drive(n)


def drive_from_json(path: str | Path, n: int) -> Drive:
    """A drive from a JSON object of :data:`FIELDS` (others, e.g. notes, are ignored)."""
    spec = json.loads(Path(path).read_text())
    values = spec.get("drive", spec)
    unknown = set(values) - set(FIELDS)
    if unknown:
        raise ValueError(f"{path}: unknown drive field(s) {sorted(unknown)}; known: {FIELDS}")
    return drive(n, **values)


def drive_as_dict(d: Drive | None) -> dict | None:
    """The drive's fields as JSON-able lists (the inverse of :func:`drive`); ``None``
    for no drive."""
    if d is None:
        return None

    def py(x):
        x = np.asarray(x)
        return x.item() if x.ndim == 0 else x.tolist()

    losses = {"viscous": d.losses.viscous, "coulomb": d.losses.coulomb}
    return {f: py(losses[f] if f in losses else getattr(d, f)) for f in FIELDS}


def drive_init(q0) -> DriveState:
    """At rest: setpoint, motor and previous command at ``q0``, no integral."""
    q0 = jnp.asarray(q0, jnp.float32)
    return DriveState(setpoint=q0, integral=jnp.zeros_like(q0), motor=q0, command=q0)


def drive_substep(
    d: Drive, state: DriveState, command, j, q, qd, bias, stiffness, dt: float
) -> tuple[DriveState, jnp.ndarray, jnp.ndarray]:
    """Physics step ``j`` of a tick under ``command``: the new state, the motor position
    for the spring (``ctrl``) and the extra joint torque (damping across the spring
    and the drive's losses)."""
    u = jnp.where(j < d.latency_steps, state.command, command)
    step = d.rate_limit * dt
    p = jnp.where(
        jnp.isfinite(d.rate_limit), state.setpoint + jnp.clip(u - state.setpoint, -step, step), u
    )
    integral = state.integral + d.servo_ki * dt * (p - q)
    target = p + integral + d.gravity_ff * bias / stiffness
    alpha = -jnp.expm1(-dt / jnp.maximum(d.servo_tau, 1e-12))
    m = jnp.where(d.servo_tau > 0, state.motor + alpha * (target - state.motor), target)
    torque = d.spring_damping * ((m - state.motor) / dt - qd) + friction_torque(d.losses, qd)
    return state.replace(setpoint=p, integral=integral, motor=m), m, torque


def end_of_tick(state: DriveState, command) -> DriveState:
    """Remember this tick's command (what a late first step of the next tick gets)."""
    return state.replace(command=jnp.asarray(command, jnp.float32))
