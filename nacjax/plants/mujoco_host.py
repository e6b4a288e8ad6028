"""The host side of the MuJoCo C physics: NumPy functions that a compiled program
calls back into (:func:`nacjax._host.host_call`) where the compiled tick
(:mod:`nacjax.plants.mj_tick`) is not used, and the per-plant pool of models both
share. Each tick's words follow :mod:`nacjax.plants.tick_layout`. This path is the
fallback (no C++ compiler, another backend, ``NACJAX_C_TICK=python``) and the
reference the compiled tick is tested against, bit for bit.
"""

from __future__ import annotations

import copy
import functools
import os
import threading

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from nacjax.plants import tick_layout

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


CONTROLS = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED


class Models:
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

    def with_fields(self, words: np.ndarray, body: int) -> list[mujoco.MjModel]:
        """The first ``len(words)`` models, each with the model fields of its row of the
        tick's float32 words (:data:`~nacjax.plants.tick_layout.MODEL_FIELDS`: spring
        stiffness, payload mass and inertia, joint damping, friction) written where they
        changed."""
        batch, n = len(words), self.n
        at = tick_layout.offsets(n, drive=False)
        first, last = tick_layout.MODEL_FIELDS[0], tick_layout.MODEL_FIELDS[-1]
        fields = words[:, at[first].start : at[last].stop]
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
        x = words.astype(np.float64)
        for i in changed:
            m, row = self.models[i], x[i]
            m.actuator_gainprm[:, 0] = row[at["stiffness"]]
            m.actuator_biasprm[:, 1] = -row[at["stiffness"]]
            if body >= 0:
                payload = row[at["payload"]]
                m.body_mass[body] = payload[0]
                m.body_inertia[body] = payload[1:]
            m.dof_damping[:] = row[at["damping"]]
        self.written = fields.copy()
        self.written_key = key
        friction = words[:, at["friction"]]
        self.rubbing = friction[:, : 3 * n].any(axis=1)  # viscous, Coulomb, static
        self.friction = friction.astype(np.float64).reshape(batch, 5, n)
        return self.models[:batch]


@functools.lru_cache(maxsize=8)
def pool_of(path: str, keep: str | None) -> Models:
    """The pool of models of plant file ``path`` (one per process and file)."""
    return Models(path, keep)


def _friction_np(fr, v):
    """:func:`nacjax.plants.friction.friction_torque` in NumPy; ``fr`` ``(5, ..., n)``."""
    b, fc, fs, vs, ve = fr
    level = fc + (fs - fc) * np.exp(-np.square(v / vs))
    return -(b * v + level * np.tanh(v / ve))


def _out(pool: Models, state: np.ndarray, bias=None) -> np.ndarray:
    """The tick's output words (:data:`~nacjax.plants.tick_layout.OUTPUT`): the state,
    then ``qpos``, ``qvel`` and the bias force (zero where not given) in float32."""
    n, w = pool.n, pool.words
    at = tick_layout.offsets(n, drive=False, out=True)
    out = np.zeros((len(state), w + tick_layout.width(n, False, out=True)), np.uint32)
    out[:, :w] = state.view(np.uint32)
    f = out[:, w:].view(np.float32)
    f[:, at["qpos"]] = state[:, 1 : 1 + n]  # the full physics state: time, qpos, qvel, …
    f[:, at["qvel"]] = state[:, 1 + n : 1 + 2 * n]
    if bias is not None:
        f[:, at["bias"]] = bias
    return out


def reset_host(path, keep, qv):
    pool = pool_of(path, keep)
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


def tick_host(path, keep, body, n_sub, words):
    """One tick of a batch; ``words`` ``(..., 2 S + 9 n + 4)``: per rollout the state,
    then the float32 words of :data:`~nacjax.plants.tick_layout.INPUT` (the bias force
    not used: no drive here)."""
    pool = pool_of(path, keep)
    lead, n, w = words.shape[:-1], pool.n, pool.words
    words = words.reshape(-1, words.shape[-1])
    state = words[:, :w].view(np.float64)
    x = words[:, w:].view(np.float32)
    batch = len(x)
    with pool.lock:
        models = pool.with_fields(x, body)
        command = x[:, tick_layout.offsets(n, drive=False)["command"]]
        if batch == 1:  # one rollout: mj_step here, no hand-off to the pool
            return (_one_tick(pool, models[0], n_sub, state[0], command[0]).reshape(lead + (-1,)),)
        u = command.astype(np.float64)
        if not pool.rubbing.any():  # the command held over every substep: one call
            control = np.concatenate([u, np.zeros((batch, n))], axis=1)[:, None]
            state = _rollout(models, pool, state, control, n_sub)
        else:  # friction from each substep's velocity: one call per substep
            fr = pool.friction.transpose(1, 0, 2)
            for _ in range(n_sub):
                tau = _friction_np(fr, state[:, 1 + n : 1 + 2 * n])
                state = _rollout(models, pool, state, np.concatenate([u, tau], axis=1)[:, None], 1)
    return (_out(pool, state).reshape(lead + (-1,)),)


def _one_tick(pool: Models, m, n_sub: int, state, u) -> np.ndarray:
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
    at = tick_layout.offsets(n, drive=False, out=True)
    out = np.zeros(w + tick_layout.width(n, False, out=True), np.uint32)
    mujoco.mj_getState(m, d, out[:w].view(np.float64), SPEC)
    f = out[w:].view(np.float32)
    f[at["qpos"]], f[at["qvel"]] = d.qpos, d.qvel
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


def mass_host(path, keep, body, words):
    pool = pool_of(path, keep)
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
