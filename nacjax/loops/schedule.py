"""The slow loop's schedule: when the buffer records, when updates start and when
their weights take effect.

:class:`SlowSchedule` holds the times in seconds (traced, so rollouts with different
update periods share one compiled program); :func:`schedule_ticks` turns them into
control ticks, :func:`update_due` is the one rule of when an update starts and
:func:`effect_tick` when its weights are in use. The slow loop
(:mod:`nacjax.loops.slow`), the realtime runner, the NumPy baseline and the bench's cost
model all read the schedule through these.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.loops.slow_update import SlowUpdateGains, slow_update_gains

NEVER = 2**30  # a tick no run reaches


@struct.dataclass
class SlowSchedule:
    """When to collect and update (seconds; traced, batchable).

    Attributes:
      collect_on_time: the buffer records from this time on.
      first_update_time: the first update starts here (``inf``: never, system II).
      period: time between update starts (the slow period, e.g. 25 s).
      latency: an update's weights take effect this long after it starts, rounded up
        to the slow loop's block (:func:`effect_tick`).
      update: the slow update's learning rate and regularisation.
    """

    collect_on_time: jnp.ndarray
    first_update_time: jnp.ndarray
    period: jnp.ndarray
    latency: jnp.ndarray
    update: SlowUpdateGains


def slow_schedule(
    collect_on_time=0.0,
    first_update_time=jnp.inf,
    period=25.0,
    latency=0.0,
    learning_rate=1e-3,
    prox=1e-3,
    l2=0.0,
) -> SlowSchedule:
    """A validated schedule (events in order, period > 0, latency >= 0)."""
    vals = [float(v) for v in (collect_on_time, first_update_time, period, latency)]
    if vals[2] <= 0 or vals[3] < 0:
        raise ValueError(f"update period must be > 0 and latency >= 0, got {vals[2]}, {vals[3]}")
    if vals[1] < vals[0]:
        raise ValueError(f"first_update_time {vals[1]} s is before collect_on_time {vals[0]} s")
    f = np.float32
    return SlowSchedule(
        f(vals[0]), f(vals[1]), f(vals[2]), f(vals[3]), slow_update_gains(learning_rate, prox, l2)
    )


class ScheduleTicks(NamedTuple):
    """An :class:`SlowSchedule` in control ticks (int32, traced).

    ``collect``: first recorded tick; ``first``: first update's tick; ``period`` and
    ``latency`` in ticks; ``never``: no update at all (``first_update_time = inf``).
    """

    collect: jnp.ndarray
    first: jnp.ndarray
    period: jnp.ndarray
    latency: jnp.ndarray
    never: jnp.ndarray


def schedule_ticks(schedule: SlowSchedule, dt: float) -> ScheduleTicks:
    """The schedule's times as ticks of ``dt``: events at the first tick at or after
    their time (far future or ``inf``: tick :data:`NEVER`), period and latency rounded."""

    def to_tick(time):
        return jnp.ceil(jnp.minimum(time / dt, float(NEVER)) - 1e-6).astype(jnp.int32)

    return ScheduleTicks(
        collect=to_tick(schedule.collect_on_time),
        first=to_tick(schedule.first_update_time),
        period=jnp.maximum(jnp.round(schedule.period / dt), 1).astype(jnp.int32),
        latency=jnp.round(schedule.latency / dt).astype(jnp.int32),
        never=~jnp.isfinite(schedule.first_update_time),
    )


def effect_tick(ticks: ScheduleTicks, end, block_ticks: int):
    """The tick from which the weights of an update started at tick ``end`` (a block's
    end) are in use: ``latency`` later, rounded up to a block's start. The weights in
    use change only between blocks, so no tick of the fast loop chooses between two
    sets of weights (a choice per tick reads every rollout's weights twice a tick: a
    quarter of the fast loop's time at batch 4096 on a GPU). The realtime runner calls
    it too."""
    blocks = (ticks.latency + block_ticks - 1) // block_ticks
    return end + blocks * block_ticks


def update_due(ticks: ScheduleTicks, end):
    """Whether an update starts at tick ``end`` (the end of a block): ``first`` and
    every ``period`` after it. The one rule of the schedule; the NumPy baseline and
    the bench's cost model call it too."""
    since = end - ticks.first
    return (~ticks.never) & (since >= 0) & (since % ticks.period == 0)
