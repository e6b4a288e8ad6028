"""The slow loop: regressor updates by online backpropagation around the fast loop.

An outer ``lax.scan`` over blocks of ``block_ticks`` control ticks (the common
slow tick); inside, the fast loop of :mod:`nacjax.rollout` with the data buffer
filled while collection is on. At the end of a block an update is *due* when
the schedule says so; it trains the regressor on the buffer with ``â`` frozen
(:func:`nacjax.learning.online.slow_update`) and the new weights take effect
``latency`` seconds later. Everything in the schedule is traced, so rollouts with
different update periods share one compiled program (a per-rollout mask, not a
different loop).

    run = make_learning_rollout(plant, controller, LoopConfig(n_ticks), OnlineConfig())
    final, log, updates = jax.jit(run)(inputs, schedule)
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from nacjax.controllers import Controller
from nacjax.learning.online import Buffer, SlowUpdateConfig, buffer_init, buffer_push, slow_update
from nacjax.plants import Plant
from nacjax.rollout import Carry, LoopConfig, RolloutInputs, initial_carry, make_tick


@struct.dataclass
class OnlineSchedule:
    """When to collect and update (seconds; traced, batchable).

    Attributes:
      collect_on_time: the buffer records from this time on.
      first_update_time: the first update starts here (``inf``: never, system II).
      period: time between update starts (the slow period, e.g. 25 s).
      latency: an update's weights take effect this long after it starts.
    """

    collect_on_time: jnp.ndarray
    first_update_time: jnp.ndarray
    period: jnp.ndarray
    latency: jnp.ndarray


def online_schedule(
    collect_on_time=0.0, first_update_time=jnp.inf, period=25.0, latency=0.0
) -> OnlineSchedule:
    """A validated schedule (events in order, period > 0, latency >= 0)."""
    vals = [float(v) for v in (collect_on_time, first_update_time, period, latency)]
    if vals[2] <= 0 or vals[3] < 0:
        raise ValueError(f"update period must be > 0 and latency >= 0, got {vals[2]}, {vals[3]}")
    if vals[1] < vals[0]:
        raise ValueError(f"first_update_time {vals[1]} s is before collect_on_time {vals[0]} s")
    f = jnp.float32
    return OnlineSchedule(f(vals[0]), f(vals[1]), f(vals[2]), f(vals[3]))


@dataclasses.dataclass(frozen=True)
class OnlineConfig:
    """Static shape of the slow loop: slow tick, buffer size, update settings."""

    block_ticks: int = 100
    buffer_capacity: int = 2500
    update: SlowUpdateConfig = SlowUpdateConfig()


class LearnCarry(NamedTuple):
    fast: Carry
    buffer: Buffer
    active: dict
    pending: dict
    apply_tick: jnp.ndarray
    key: jax.Array


def _tree_where(c, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(c, x, y), a, b)


def make_learning_rollout(
    plant: Plant, controller: Controller, loop: LoopConfig, online: OnlineConfig
):
    """A pure function ``(inputs, schedule) -> (LearnCarry, Log, update_log)``."""
    if loop.n_ticks % online.block_ticks:
        raise ValueError(
            f"n_ticks {loop.n_ticks} must be a multiple of block_ticks {online.block_ticks}"
        )
    tick = make_tick(plant, controller, loop)
    dt = plant.control_dt
    n_blocks = loop.n_ticks // online.block_ticks

    def run(inputs: RolloutInputs, schedule: OnlineSchedule):
        carry = LearnCarry(
            fast=initial_carry(plant, controller, inputs),
            buffer=buffer_init(online.buffer_capacity, plant.n_joints),
            active=inputs.net.regressor,
            pending=inputs.net.regressor,
            apply_tick=jnp.int32(2**30),
            key=jax.random.fold_in(inputs.key, 1),
        )
        collect_tick = jnp.ceil(schedule.collect_on_time / dt - 1e-6)
        first_tick = jnp.ceil(jnp.minimum(schedule.first_update_time, 1e9) / dt - 1e-6).astype(
            jnp.int32
        )
        period_ticks = jnp.maximum(jnp.round(schedule.period / dt), 1).astype(jnp.int32)
        latency_ticks = jnp.round(schedule.latency / dt).astype(jnp.int32)
        never = ~jnp.isfinite(schedule.first_update_time)

        def fast_tick(lc: LearnCarry, k):
            reg = _tree_where(k >= lc.apply_tick, lc.pending, lc.active)
            fast, log, (meas, theta_m) = tick(lc.fast, inputs, reg, k)
            buf = buffer_push(lc.buffer, theta_m, meas.q, meas.qd, k >= collect_tick)
            return lc._replace(fast=fast, buffer=buf, active=reg), log

        def block(lc: LearnCarry, b):
            ks = b * online.block_ticks + jnp.arange(online.block_ticks, dtype=jnp.int32)
            lc, logs = jax.lax.scan(fast_tick, lc, ks)
            end = (b + 1) * online.block_ticks
            since = end - first_tick
            due = (~never) & (since >= 0) & (since % period_ticks == 0)
            key, k_up = jax.random.split(lc.key)

            def do(_):
                return slow_update(
                    controller.network,
                    online.update,
                    lc.active,
                    lc.fast.ctrl.a_hat,
                    lc.buffer,
                    dt,
                    k_up,
                )

            def skip(_):
                zero = jnp.float32(0.0)
                return lc.active, {
                    "mse_before": zero,
                    "mse_after": zero,
                    "accepted": jnp.bool_(False),
                    "samples": jnp.int32(0),
                }

            new_reg, info = jax.lax.cond(due, do, skip, None)
            pending = _tree_where(due, new_reg, lc.pending)
            apply_tick = jnp.where(due, end + latency_ticks, lc.apply_tick)
            info = {**info, "due": due, "time": end.astype(jnp.float32) * dt}
            return lc._replace(pending=pending, apply_tick=apply_tick, key=key), (logs, info)

        carry, (logs, updates) = jax.lax.scan(block, carry, jnp.arange(n_blocks, dtype=jnp.int32))
        logs = jax.tree_util.tree_map(lambda x: x.reshape((loop.n_ticks,) + x.shape[2:]), logs)
        return carry, logs, updates

    return run
