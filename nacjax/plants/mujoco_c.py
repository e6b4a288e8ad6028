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
per rollout each way (the state, then the tick's float32 inputs; the state, then
``qpos`` and ``qvel``): each array more is a cost of every tick. Every tick writes the variation's fields of the time
(spring stiffness, payload mass and inertia) into one ``MjModel`` per rollout, as
the MJX step writes them into its model, and the MJX model's joint damping (where
identified values go); friction torque enters as
``qfrc_applied``, computed from the velocity at the start of each substep as in
the MJX step.

What this path does not do: gradients (no derivative of a callback: tuning and
identification differentiate the MJX step). The series-elastic drive
(:mod:`nacjax.plants.drive`, which needs MuJoCo's bias force inside every substep)
runs in the compiled tick only; where the tick is the host call, a plant or variation
with a drive is refused with a message.
"""

from __future__ import annotations

import copy
import functools
import os
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import rollout as mj_rollout

from nacjax._host import host_call
from nacjax.plants import mj_tick

PHYSICS = ("mjx", "c")
SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CONTROLS = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED


@struct.dataclass
class CData:
    """One rollout's MuJoCo C state between control ticks.

    Attributes:
      qpos: ``(n,)`` joint positions, float32 (what the controller and the log read).
      qvel: ``(n,)`` joint velocities, float32.
      bias: ``(n,)`` MuJoCo's bias force (``qfrc_bias``) of the last substep, float32,
        as MJX's ``Data.qfrc_bias`` after a step (the drive's gravity feedforward; the
        host call, which steps no drive, leaves it zero after the first tick).
      bits: ``(2 S,)`` uint32, the float64 full physics state (``S`` =
        ``mj_stateSize(model, mjSTATE_FULLPHYSICS)``) as 32-bit words.
    """

    qpos: jnp.ndarray
    qvel: jnp.ndarray
    bias: jnp.ndarray
    bits: jnp.ndarray


class _Models:
    """The MuJoCo models and data of one plant file: one model per rollout (its
    variation's fields written in each tick where they changed), one data per thread,
    a lock (the models are shared by every call of this file)."""

    def __init__(self, path: str, keep: str | None):
        from nacjax.plants.model import load_mjmodel

        self.base = load_mjmodel(path, keep=keep)
        self.models: list[mujoco.MjModel] = []
        self.written: np.ndarray | None = None  # the fields the models hold
        self.written_key = b""  # their bytes, for the check of each tick
        self.rubbing = np.zeros(0, bool)  # per model: friction on (its fields say)
        self.datas = [mujoco.MjData(self.base) for _ in range(os.cpu_count() or 1)]
        self.lock = threading.Lock()
        self.n = self.base.nv
        self.words = 2 * mujoco.mj_stateSize(self.base, SPEC)
        self.ffi_pool = None  # the compiled tick's models and data (mj_tick.pool_number)

    def with_fields(self, fields: np.ndarray, body: int) -> list[mujoco.MjModel]:
        """The first ``len(fields)`` models, each with its row of ``fields`` (float32
        ``(B, 7 n + 4)``: spring stiffness, payload mass and inertia, joint damping,
        the five friction fields) written where it changed."""
        batch, n = len(fields), self.n
        key = fields.tobytes()  # the fields of every tick after the first: unchanged
        if key == self.written_key:
            return self.models[:batch]
        while len(self.models) < batch:
            self.models.append(copy.copy(self.base))
            self.written, self.written_key = None, b""
        if self.written is None or self.written.shape != fields.shape:
            changed = range(batch)
        else:
            changed = np.flatnonzero((fields != self.written).any(axis=1))
        x = fields.astype(np.float64)
        for i in changed:
            m, row = self.models[i], x[i]
            m.actuator_gainprm[:, 0] = row[:n]
            m.actuator_biasprm[:, 1] = -row[:n]
            if body >= 0:
                m.body_mass[body] = row[n]
                m.body_inertia[body] = row[n + 1 : n + 4]
            m.dof_damping[:] = row[n + 4 : 2 * n + 4]
        self.written = fields.copy()
        self.written_key = key
        self.rubbing = fields[:, 2 * n + 4 : 5 * n + 4].any(axis=1)  # viscous, Coulomb, static
        self.friction = x[:, 2 * n + 4 :].reshape(batch, 5, n)
        return self.models[:batch]


@functools.lru_cache(maxsize=8)
def _models(path: str, keep: str | None) -> _Models:
    return _Models(path, keep)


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


def _friction_np(fr, v):
    """:func:`nacjax.plants.friction.friction_torque` in NumPy; ``fr`` ``(5, ..., n)``."""
    b, fc, fs, vs, ve = fr
    level = fc + (fs - fc) * np.exp(-np.square(v / vs))
    return -(b * v + level * np.tanh(v / ve))


def _out(pool: _Models, state: np.ndarray, bias=None) -> np.ndarray:
    """``(B, 2 S + 3 n)`` words: the state, then ``qpos``, ``qvel`` and the bias force
    (zero where not given) in float32."""
    n, w = pool.n, pool.words
    out = np.zeros((len(state), w + 3 * n), np.uint32)
    out[:, :w] = state.view(np.uint32)
    f = out[:, w:].view(np.float32)
    f[:, : 2 * n] = state[:, 1 : 1 + 2 * n]  # qpos, qvel (nq = nv = n)
    if bias is not None:
        f[:, 2 * n :] = bias
    return out


def _reset_host(path, keep, qv):
    pool = _models(path, keep)
    lead, n = qv.shape[:-1], pool.n
    qv = qv.reshape(-1, 2 * n)
    d = mujoco.MjData(pool.base)
    state = np.empty((len(qv), pool.words // 2))
    bias = np.empty((len(qv), n))
    for i in range(len(qv)):
        d.time, d.qpos[:], d.qvel[:] = 0.0, qv[i, :n], qv[i, n:]
        mujoco.mj_getState(pool.base, d, state[i], SPEC)
        mujoco.mj_forward(pool.base, d)  # the bias force at the start, as MJX's reset
        bias[i] = d.qfrc_bias
    return (_out(pool, state, bias).reshape(lead + (-1,)),)


def _tick_host(path, keep, body, n_sub, words):
    """One tick of a batch; ``words`` ``(..., 2 S + 9 n + 4)``: per rollout the state,
    then in float32 the command, the fields of :meth:`_Models.with_fields` and the
    bias force (not used: no drive here)."""
    pool = _models(path, keep)
    lead, n, w = words.shape[:-1], pool.n, pool.words
    words = words.reshape(-1, words.shape[-1])
    state = words[:, :w].view(np.float64)
    x = words[:, w:].view(np.float32)
    batch = len(x)
    with pool.lock:
        models = pool.with_fields(x[:, n : 8 * n + 4], body)
        if batch == 1:  # one rollout: mj_step here, no hand-off to the pool
            return (_one_tick(pool, models[0], n_sub, state[0], x[0, :n]).reshape(lead + (-1,)),)
        u = x[:, :n].astype(np.float64)
        if not pool.rubbing.any():  # the command held over every substep: one call
            control = np.concatenate([u, np.zeros((batch, n))], axis=1)[:, None]
            state = _rollout(models, pool, state, control, n_sub)
        else:  # friction from each substep's velocity: one call per substep
            fr = pool.friction.transpose(1, 0, 2)
            for _ in range(n_sub):
                tau = _friction_np(fr, state[:, 1 + n : 1 + 2 * n])
                state = _rollout(models, pool, state, np.concatenate([u, tau], axis=1)[:, None], 1)
    return (_out(pool, state).reshape(lead + (-1,)),)


def _one_tick(pool: _Models, m, n_sub: int, state, u) -> np.ndarray:
    """One rollout's tick by ``mj_step``, the result written straight into the words."""
    d, n, w = pool.datas[0], pool.n, pool.words
    mujoco.mj_setState(m, d, state, SPEC)
    d.ctrl[:] = u
    if pool.rubbing[0]:
        fr, applied = pool.friction[0], d.qfrc_applied
        for _ in range(n_sub):
            applied[:] = _friction_np(fr, d.qvel)
            mujoco.mj_step(m, d)
    else:
        d.qfrc_applied[:] = 0.0
        mujoco.mj_step(m, d, n_sub)
    out = np.zeros(w + 3 * n, np.uint32)
    mujoco.mj_getState(m, d, out[:w].view(np.float64), SPEC)
    f = out[w:].view(np.float32)
    f[:n], f[n : 2 * n] = d.qpos, d.qvel
    return out


def _rollout(models, pool, state, control, nstep):
    out, _ = mj_rollout.rollout(
        models,
        pool.datas,
        state,
        control,
        control_spec=CONTROLS,
        nstep=nstep,
        persistent_pool=True,
    )
    return out[:, -1]


def _mass_host(path, keep, body, words):
    pool = _models(path, keep)
    lead, n, w = words.shape[:-1], pool.n, pool.words
    words = words.reshape(-1, words.shape[-1])
    state = words[:, :w].view(np.float64)
    payload = words[:, w:].view(np.float32).astype(np.float64)  # mass, inertia (3)
    out = np.empty((len(state), n, n))
    with pool.lock:
        m, d = pool.base, pool.datas[0]
        saved = (float(m.body_mass[body]), m.body_inertia[body].copy()) if body >= 0 else None
        for i in range(len(state)):
            if body >= 0:
                m.body_mass[body], m.body_inertia[body] = payload[i, 0], payload[i, 1:]
            mujoco.mj_setState(m, d, state[i], SPEC)
            mujoco.mj_forward(m, d)
            mujoco.mj_fullM(m, d, out[i])
        if saved is not None:
            m.body_mass[body], m.body_inertia[body] = saved
    return (out.astype(np.float32).reshape(lead + (n, n)),)


def _words(x) -> jnp.ndarray:
    return jax.lax.bitcast_convert_type(jnp.asarray(x, jnp.float32), jnp.uint32)


def _data(pool: _Models, out) -> CData:
    w, n = pool.words, pool.n
    f = jax.lax.bitcast_convert_type(out[w : w + 3 * n], jnp.float32)
    return CData(qpos=f[:n], qvel=f[n : 2 * n], bias=f[2 * n :], bits=out[:w])


NO_DERIVATIVE = (
    "the MuJoCo C physics (physics 'c') has no derivatives: differentiate a plant "
    "stepped by MJX (plants.with_physics(plant, 'mjx'); for a scenario "
    "nacjax.tuning.differentiable(config))"
)


def _call(fn, pool: _Models, words) -> CData:
    shape = jax.ShapeDtypeStruct((pool.words + 3 * pool.n,), jnp.uint32)
    (out,) = host_call(fn, (shape,), words, no_derivative=NO_DERIVATIVE)
    return _data(pool, out)


def reset(plant, q, v) -> CData:
    """The state at time 0 with joint positions ``q`` and velocities ``v``."""
    pool = _models(plant.path, plant.payload_name)
    fn = functools.partial(_reset_host, plant.path, plant.payload_name)
    return _call(fn, pool, jnp.concatenate([q, v]).astype(jnp.float32))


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
    f = select(
        t >= variation.friction_switch_time, variation.friction_before, variation.friction_after
    )
    inputs = [
        theta_m,
        plant.stiffness * variation.stiffness_scale,
        _payload(plant, variation, t),
        plant.model.dof_damping,  # identified values land here (plant_with)
        f.viscous,
        f.coulomb,
        f.static,
        f.stribeck_velocity,
        f.smoothing_velocity,
        data.bias,
    ]
    if drive is not None:
        loss = drive.losses
        inputs += [
            drive.rate_limit,
            drive.servo_tau,
            drive.servo_ki,
            drive.spring_damping,
            loss.viscous,
            loss.coulomb,
            loss.static,
            loss.stribeck_velocity,
            loss.smoothing_velocity,
            jnp.stack([drive.latency_steps.astype(jnp.float32), drive.gravity_ff]),
            drive_state.setpoint,
            drive_state.integral,
            drive_state.motor,
            drive_state.command,
        ]
    pool = _models(plant.path, plant.payload_name)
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
            ds = jax.lax.bitcast_convert_type(out[w + 3 * n :], jnp.float32)
            drive_state = drive_state.replace(  # the command: plants.step's end_of_tick
                setpoint=ds[:n], integral=ds[n : 2 * n], motor=ds[2 * n :]
            )
        return _data(pool, out), drive_state
    fn = functools.partial(
        _tick_host, plant.path, plant.payload_name, plant.payload_body, plant.n_substeps
    )
    return _call(fn, pool, words), drive_state


def mass_matrix(plant, variation, data: CData, t) -> jnp.ndarray:
    """``M(θ)`` ``(n, n)`` at ``data``, with the payload of time ``t``."""
    n = plant.n_joints
    fn = functools.partial(_mass_host, plant.path, plant.payload_name, plant.payload_body)
    words = jnp.concatenate([data.bits, _words(_payload(plant, variation, t))])
    (M,) = host_call(
        fn, (jax.ShapeDtypeStruct((n, n), jnp.float32),), words, no_derivative=NO_DERIVATIVE
    )
    return M
