"""The plant's physics in MuJoCo C, called from inside the compiled loop.

On a CPU, MuJoCo C steps a serial arm several times faster than MJX, and an MJX
program takes most of its compile time tracing the physics. A plant with
``physics='c'`` (:func:`with_physics`) keeps the controller, the adaptation law
and the slow updates in the compiled program and hands each control tick's
substeps to MuJoCo C in one call for the whole batch. On a CPU backend that call is
the compiled handler of :mod:`nacjax.plants.mj_tick` (C++ built on first use; no
call back into Python; a batch split over XLA's thread pool). Elsewhere, or where
it cannot be built, or with ``NACJAX_C_TICK=python``, it is a host call
(:func:`nacjax._host.host_call`) into the NumPy functions below: a batch stepped by
``mujoco.rollout`` on a persistent thread pool, a single rollout by ``mj_step``
directly. Both do the same steps: bit for bit without friction, to the last bits of
float64 with it (the C library's ``exp`` and ``tanh`` against NumPy's;
``tests/test_mujoco_c.py``).

The state between ticks is MuJoCo's full physics state (``mjSTATE_FULLPHYSICS``)
in float64, carried through the program bit for bit as ``uint32`` words (the
program runs in float32), with float32 copies of ``qpos`` and ``qvel`` for the
controller and the log. What crosses to the host and back is one array of words
per rollout each way (the state, then the tick's float32 fields of
:mod:`nacjax.plants.tick_layout`): each array more is a cost of every tick. Every tick writes the variation's fields of the time
(spring stiffness, payload mass and inertia) into one ``MjModel`` per rollout, as
the MJX step writes them into its model, and the MJX model's joint damping (where
identified values go); friction torque enters as
``qfrc_applied``, computed from the velocity at the start of each substep as in
the MJX step.

What this path does not do: a reality gap (:class:`~nacjax.plants.inertial.BodyGap`,
refused with a message); gradients (no derivative of a callback: tuning and
identification differentiate the MJX step). The series-elastic drive
(:mod:`nacjax.plants.drive`, which needs MuJoCo's bias force inside every substep)
runs in the compiled tick only; where the tick is the host call, a plant or variation
with a drive is refused with a message.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from flax import struct

from nacjax._host import host_call
from nacjax.plants import mj_tick, tick_layout
from nacjax.plants import mujoco_host as host

PHYSICS = ("mjx", "c")


@struct.dataclass
class CData:
    """One rollout's MuJoCo C state between control ticks.

    Attributes:
      qpos: ``(n,)`` joint positions, float32 (what the controller and the log read).
      qvel: ``(n,)`` joint velocities, float32.
      bias: ``(n,)`` the bias force of the last substep, float32, as MJX's
        ``Data.qfrc_bias`` after a step: with a drive, the one its gravity feedforward
        uses (the arm's without its payload, ``plants.step.drive_bias``), else
        ``qfrc_bias`` (the host call, which steps no drive, leaves it zero after the
        first tick).
      bits: ``(2 S,)`` uint32, the float64 full physics state (``S`` =
        ``mj_stateSize(model, mjSTATE_FULLPHYSICS)``) as 32-bit words.
    """

    qpos: jnp.ndarray
    qvel: jnp.ndarray
    bias: jnp.ndarray
    bits: jnp.ndarray


def with_physics(plant, physics: str):
    """``plant`` stepped by ``physics``: ``'mjx'`` (differentiable, the GPU's) or
    ``'c'`` (MuJoCo C through a callback; a plant without a drive only)."""
    if physics not in PHYSICS:
        raise ValueError(f"physics must be one of {PHYSICS}, got {physics!r}")
    if physics == "c":
        check_drive(plant.drive, "the plant")
    return plant.replace(physics=physics)


def runs_drive() -> bool:
    """Whether the C path steps a command-path drive here (in the compiled tick)."""
    return mj_tick.available()


def check_drive(drive, what: str):
    """Refuse a drive where the C path's tick is the host call (which has none)."""
    if drive is not None and not runs_drive():
        raise ValueError(
            f"physics 'c' runs a command-path drive only in the compiled MuJoCo C tick "
            f"(nacjax.plants.mj_tick: a CPU backend and a C++ compiler); {what} has one "
            "and the tick here is the host call: use physics 'mjx'"
        )


def check_gap(variation):
    """Refuse a reality gap (the C path writes the payload's inertia, not every body's)."""
    if variation.gap is not None:
        raise ValueError(
            "physics 'c' does not run a reality gap (a variation with gap): use physics 'mjx'"
        )


def _words(x) -> jnp.ndarray:
    return jax.lax.bitcast_convert_type(jnp.asarray(x, jnp.float32), jnp.uint32)


def _data(pool: host.Models, out) -> CData:
    w, n = pool.words, pool.n
    at = tick_layout.offsets(n, drive=False, out=True)
    f = jax.lax.bitcast_convert_type(
        out[w : w + tick_layout.width(n, False, out=True)], jnp.float32
    )
    return CData(qpos=f[at["qpos"]], qvel=f[at["qvel"]], bias=f[at["bias"]], bits=out[:w])


NO_DERIVATIVE = (
    "the MuJoCo C physics (physics 'c') has no derivatives: differentiate a plant "
    "stepped by MJX (plants.with_physics(plant, 'mjx'); for a scenario "
    "nacjax.tuning.differentiable(config))"
)


def _call(fn, pool: host.Models, words) -> CData:
    shape = jax.ShapeDtypeStruct(
        (pool.words + tick_layout.width(pool.n, False, out=True),), jnp.uint32
    )
    (out,) = host_call(fn, (shape,), words, no_derivative=NO_DERIVATIVE)
    return _data(pool, out)


def reset(plant, q, v) -> CData:
    """The state at time 0 with joint positions ``q`` and velocities ``v``."""
    pool = host.pool_of(plant.path, plant.payload_name)
    fn = functools.partial(host.reset_host, plant.path, plant.payload_name)
    return _call(fn, pool, jnp.concatenate([q, v]).astype(jnp.float32))


def _friction_fields(f) -> jnp.ndarray:
    """The five friction fields of ``f`` (a :class:`~nacjax.plants.friction.FrictionParams`)
    as one ``(5, n)`` array, in the tick's order."""
    fields = (f.viscous, f.coulomb, f.static, f.stribeck_velocity, f.smoothing_velocity)
    return jnp.stack([jnp.asarray(x, jnp.float32) for x in fields])


def _payload(plant, variation, t):
    from nacjax.plants.variation import payload_at

    if plant.payload_body < 0:
        return jnp.zeros(4, jnp.float32)
    mass = payload_at(variation, t)
    inertia = 0.4 * mass * jnp.square(plant.payload_radius)  # solid sphere
    return jnp.stack([mass, inertia, inertia, inertia])


def step(plant, variation, data: CData, drive_state, t, theta_m):
    """One control tick from ``data`` at time ``t``: ``theta_m`` held over the
    plant's substeps (through the variation's drive, if it has one, from
    ``drive_state``), the variation's fields as they are at ``t``. Returns the new
    ``(data, drive_state)``."""
    from nacjax.plants.friction import select

    drive = variation.drive
    check_drive(drive, "the variation")
    check_gap(variation)
    f = select(
        t >= variation.friction_switch_time, variation.friction_before, variation.friction_after
    )
    values = {
        "command": theta_m,
        "stiffness": plant.stiffness * variation.stiffness_scale,
        "payload": _payload(plant, variation, t),
        "damping": plant.model.dof_damping,  # identified values land here (plant_with)
        "friction": _friction_fields(f),
        "bias": data.bias,
    }
    if drive is not None:
        values |= {
            "rate_limit": drive.rate_limit,
            "servo_tau": drive.servo_tau,
            "servo_ki": drive.servo_ki,
            "spring_damping": drive.spring_damping,
            "losses": _friction_fields(drive.losses),
            "latency_gravity_ff": jnp.stack(
                [drive.latency_steps.astype(jnp.float32), drive.gravity_ff]
            ),
            "setpoint": drive_state.setpoint,
            "integral": drive_state.integral,
            "motor": drive_state.motor,
            "last_command": drive_state.command,
        }
    inputs = [values[name] for name, _, _ in tick_layout.fields(drive is not None)]
    pool = host.pool_of(plant.path, plant.payload_name)
    words = jnp.concatenate(
        [
            data.bits,
            _words(jnp.concatenate([jnp.ravel(jnp.asarray(x, jnp.float32)) for x in inputs])),
        ]
    )
    if mj_tick.available():  # the compiled handler: no call back into Python
        out = mj_tick.tick(
            pool, words, plant.payload_body, plant.n_substeps, drive is not None, NO_DERIVATIVE
        )
        if drive is not None:
            n, w = pool.n, pool.words
            at = tick_layout.offsets(n, drive=True, out=True)
            ds = jax.lax.bitcast_convert_type(out[w:], jnp.float32)
            drive_state = drive_state.replace(  # the command: plants.step's end_of_tick
                setpoint=ds[at["setpoint"]], integral=ds[at["integral"]], motor=ds[at["motor"]]
            )
        return _data(pool, out), drive_state
    fn = functools.partial(
        host.tick_host, plant.path, plant.payload_name, plant.payload_body, plant.n_substeps
    )
    return _call(fn, pool, words), drive_state


def mass_matrix(plant, variation, data: CData, t) -> jnp.ndarray:
    """``M(θ)`` ``(n, n)`` at ``data``, with the payload of time ``t``."""
    n = plant.n_joints
    fn = functools.partial(host.mass_host, plant.path, plant.payload_name, plant.payload_body)
    words = jnp.concatenate([data.bits, _words(_payload(plant, variation, t))])
    (M,) = host_call(
        fn, (jax.ShapeDtypeStruct((n, n), jnp.float32),), words, no_derivative=NO_DERIVATIVE
    )
    return M
