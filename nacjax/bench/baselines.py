"""What a user would write without nacjax: MuJoCo C physics, the controller in NumPy.

The same scenario as the nacjax program (Baxter, adaptive controller, slow
updates): ``sequential`` steps one rollout with ``mj_step`` and runs the
controller and the adaptation law in NumPy, tick by tick; ``threaded`` steps a
whole batch one control tick at a time with ``mujoco.rollout`` on every core and
runs the controller batched over rollouts in NumPy. Both call nacjax's jitted
slow update (on the CPU) at the update times, as a user reusing the training
code would; the output is the error, for a check against the nacjax run.
"""

from __future__ import annotations

import functools
import math
import os
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from nacjax import _xla, plants
from nacjax.controllers import Reference
from nacjax.loops.buffer import Buffer
from nacjax.loops.slow_update import slow_update


def _np_tree(tree):
    return jax.tree_util.tree_map(lambda x: np.asarray(x, np.float32), tree)


def numpy_regressor(w, mean, std, qd1, q, qd2, qdd, position_feature=False):
    """``Y`` for a batch ``(B, n)`` of inputs, exchange-symmetric like the network
    (with ``position_feature``, ``θ`` is the first column, as in ``NetworkConfig``)."""

    def one(v1, v2):
        x = (np.stack([v1, q, v2, qdd], axis=1) - mean) / std  # (B, 4, n)
        h = np.tanh(np.concatenate([x[:, 1], x[:, 2]], -1) @ w["fc1"]["kernel"] + w["fc1"]["bias"])
        h = np.tanh(h @ w["fc2"]["kernel"] + w["fc2"]["bias"])
        h = h @ w["fc3"]["kernel"] + w["fc3"]["bias"]
        ch = np.stack([h, x[:, 0], x[:, 3]], axis=-1)  # (B, n, 3)
        ch = np.tanh(ch @ w["conv1"]["kernel"] + w["conv1"]["bias"])
        return np.tanh(ch @ w["conv2"]["kernel"] + w["conv2"]["bias"])  # (B, n, N)

    y = 0.5 * (one(qd1, qd2) + one(qd2, qd1))
    if position_feature:
        y = np.concatenate([q[..., None].astype(y.dtype), y], axis=-1)
    return y


class NumpyController:
    """The adaptive controller and the paper's law for a batch, in NumPy (float32)."""

    def __init__(self, cfg, plant, params, batch, position_feature=False):
        self.position_feature = position_feature
        n = plant.n_joints
        self.lam = np.asarray(cfg.gains(n).adaptive.lam, np.float32)
        self.ks = np.asarray(cfg.gains(n).adaptive.ks, np.float32)
        self.P = np.float32(cfg.law.P)
        self.dt = np.float32(1.0 / cfg.run.control_hz)
        self.lo, self.hi = (np.asarray(plant.joint_range, np.float32)[:, i] for i in (0, 1))
        self.step_max = np.asarray(plant.velocity_limit, np.float32) * self.dt
        self.set_regressor(params.regressor)
        self.a = np.tile(np.asarray(params.a, np.float32), (batch, 1))

    def set_regressor(self, reg):
        self.w = _np_tree(reg["weights"])
        self.mean = np.asarray(reg["stats"].mean, np.float32)
        self.std = np.asarray(reg["stats"].std, np.float32)

    def __call__(self, q, qd, ref, last, adapt: bool):
        e, edot = q - ref.q, qd - ref.qd
        s = edot + self.lam * e
        qd_r, qdd_r = ref.qd - self.lam * e, ref.qdd - self.lam * edot
        Y = numpy_regressor(self.w, self.mean, self.std, qd_r, q, qd, qdd_r, self.position_feature)
        cmd = np.einsum("bnk,bk->bn", Y, self.a) - self.ks * s
        cmd = np.clip(
            cmd,
            np.maximum(self.lo, last - self.step_max),
            np.minimum(self.hi, last + self.step_max),
        )
        if adapt:
            self.a = self.a - self.dt * self.P * np.einsum("bnk,bn->bk", Y, s)
        return cmd.astype(np.float32), e


def _numpy_reference(ref):
    """The sinusoid reference as a NumPy function of time (float32), as a user's loop has it:
    evaluating the JAX one op by op would add ~0.2 ms of dispatch per tick."""
    amp, freq, phase, offset = (
        np.asarray(x, np.float32) for x in (ref.amplitude, ref.frequency, ref.phase, ref.offset)
    )
    w = np.float32(2 * np.pi) * freq

    def at(t):
        arg = w * np.float32(t) + phase
        return Reference(
            q=offset + np.sum(amp * np.sin(arg), axis=-1),
            qd=np.sum(amp * w * np.cos(arg), axis=-1),
            qdd=-np.sum(amp * w * w * np.sin(arg), axis=-1),
        )

    return at


def run_baseline(cfg, plant, network, params, batch: int, kind: str, nthread: int | None = None):
    """Run ``batch`` rollouts of ``cfg`` the ``kind`` way; ``(wall_s, errors (B, T, n))``."""
    m = plants.load_mjmodel(plant.path)  # the model nacjax runs (static bodies fused)
    n_sub = plant.n_substeps
    n_ticks = cfg.n_ticks
    dt = 1.0 / cfg.run.control_hz
    ref = cfg.make_reference(plant)
    ref_at = _numpy_reference(ref)
    ctrl = NumpyController(cfg, plant, params, batch, network.config.position_feature)
    q0 = np.asarray(cfg.initial_position(plant, ref), np.float64)
    slow_cfg = cfg.slow()
    stride = slow_cfg.buffer_stride
    cap = slow_cfg.buffer_capacity
    bufs = [([], [], []) for _ in range(batch)]
    update_fn, gains = _update_fn(network, slow_cfg.update, dt * stride), cfg.slow_schedule().update
    # the update keys of nacjax's slow loop: one split per block of the carried key
    key = jax.random.fold_in(jax.random.PRNGKey(cfg.run.seed), 1)
    regs = None
    pay_body = plant.payload_body
    if kind != "sequential":  # one MjData per rollout thread
        datas = [mujoco.MjData(m) for _ in range(nthread or os.cpu_count())]
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.ctrl[:] = q0
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((batch, mujoco.mj_stateSize(m, spec)))
    mujoco.mj_getState(m, d, state[0], spec)
    state[:] = state[0]
    last = np.tile(q0.astype(np.float32), (batch, 1))
    errs = np.zeros((batch, n_ticks, plant.n_joints), np.float32)
    collect_tick = math.ceil(cfg.schedule.collect_on_s / dt - 1e-6)
    update_ticks = set(cfg.update_ticks().tolist())
    t0 = time.perf_counter()
    for k in range(n_ticks):
        t = k * dt
        if t >= cfg.plant.payload_s and m.body_mass[pay_body] != cfg.plant.payload_kg:
            m.body_mass[pay_body] = cfg.plant.payload_kg  # the same for every rollout here
            r = plant.payload_radius
            m.body_inertia[pay_body] = 0.4 * cfg.plant.payload_kg * float(r) ** 2
        q = state[:, 1 : 1 + m.nq].astype(np.float32)
        qd = state[:, 1 + m.nq : 1 + m.nq + m.nv].astype(np.float32)
        r_t = ref_at(t)
        cmd, e = ctrl(q, qd, r_t, last, adapt=t >= cfg.law.adapt_on_s)
        errs[:, k] = e
        if k >= collect_tick and (k - collect_tick) % stride == 0:
            for b in range(batch):
                bufs[b][0].append(cmd[b])
                bufs[b][1].append(q[b])
                bufs[b][2].append(qd[b])
        last = cmd
        controls = np.repeat(cmd[:, None, :].astype(np.float64), n_sub, axis=1)
        if kind == "sequential":
            for b in range(batch):
                mujoco.mj_setState(m, d, state[b], spec)
                d.ctrl[:] = cmd[b]
                for _ in range(n_sub):
                    mujoco.mj_step(m, d)
                mujoco.mj_getState(m, d, state[b], spec)
        else:
            st, _ = mj_rollout.rollout(m, datas, state, controls, persistent_pool=True)
            state = st[:, -1]
        end = k + 1
        if end % slow_cfg.block_ticks:
            continue
        key, k_up = jax.random.split(key)
        if end in update_ticks:
            buf = _stack_buffers(bufs, cap, plant.n_joints)
            # one key for all: the rollouts are copies, so their updates agree and one
            # set of weights serves the whole batch
            keys = jnp.broadcast_to(k_up, (batch, *k_up.shape))
            reg0 = params.regressor if regs is None else regs
            new = update_fn(reg0, jnp.asarray(ctrl.a), buf, keys, gains)
            regs = jax.tree_util.tree_map(lambda x: x[0], new)  # one regressor (batch shares it)
            ctrl.set_regressor(regs)
    return time.perf_counter() - t0, errs


@functools.lru_cache(maxsize=4)
def _update_fn(network, update_cfg, dt):
    # compiled as the update inside nacjax's MuJoCo C program is (no MJX in it)
    return _xla.jit(
        jax.vmap(
            lambda reg, a, b, k, g: slow_update(network, update_cfg, reg, a, b, dt, k, g)[0],
            in_axes=(None, 0, 0, 0, None),
        ),
        mjx=False,
    )


def _stack_buffers(bufs, cap, n):
    out = []
    for tm, q, qd in bufs:
        tm, q, qd = (np.asarray(x[-cap:], np.float32).reshape(-1, n) for x in (tm, q, qd))
        count = tm.shape[0]
        zeros = np.zeros((cap - count, n), np.float32)
        tm, q, qd = (np.concatenate([x, zeros]) for x in (tm, q, qd))
        out.append(Buffer(theta_m=tm, q=q, qd=qd, count=np.int32(count)))
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *out)
