"""A scenario lowered to the library's configs: the loop's shapes (:class:`LoopConfig`,
:class:`SlowConfig`) and its traced gains and schedule.

The gains and the schedule are written from the fields' one declaration,
``traced(default, at=LEAF)`` (:func:`~nacjax.scenario.common.traced`): the library's
default (:func:`~nacjax.controllers.default_gains`,
:func:`~nacjax.loops.slow.slow_schedule`) with every leaf a field declares set to the
field's value, or to ``lower(section)`` where the field declares that transform, as a
float32 leaf in the default's shape (a per-joint leaf takes one value for every joint or
one per joint). A leaf no field declares keeps the library's default (the gains of a
law the scenario's sections do not name).
"""

from __future__ import annotations

import numpy as np

from nacjax import controllers
from nacjax.loops.fast import LoopConfig
from nacjax.loops.slow import (
    ScheduleTicks,
    SlowConfig,
    SlowSchedule,
    schedule_ticks,
    slow_schedule,
    update_due,
)
from nacjax.loops.slow_update import SlowUpdateConfig
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import lowered, sections


def write(tree, names: list[str], value):
    """``tree`` with the leaf at ``names`` (attributes, outermost first) replaced."""
    if not names:
        return value
    head, *rest = names
    return tree.replace(**{head: write(getattr(tree, head), rest, value)})


def read(tree, names: list[str]):
    for name in names:
        tree = getattr(tree, name)
    return tree


def as_leaf(value, like, what: str):
    """``value`` as float32 in the shape of the leaf ``like`` (one value fills a leaf of
    several), a NumPy scalar where ``like`` is one."""
    v = np.asarray(value, np.float32)
    shape = np.shape(like)
    if v.shape != shape:
        if v.size != 1:
            n = shape[0] if len(shape) == 1 else shape
            raise ConfigError(f"{what} needs 1 or {n} values, got {v.size}")
        v = np.full(shape, v.reshape(-1)[0], np.float32)
    return v if isinstance(like, np.ndarray) else v[()]


def lower_into(config, root: str, template):
    """``template`` (the library's default of the part at ``root``, ``'inputs.gains'`` or
    ``'schedule'``) with every leaf under ``root`` that a field of ``config`` declares
    set from that field."""
    secs = sections(config)
    for path, (at, lower) in lowered(config).items():
        if not at.startswith(root + "."):
            continue
        section, name = path.split(".", 1)
        sec = secs[section]
        value = getattr(sec, name) if lower is None else lower(sec)
        names = at[len(root) + 1 :].split(".")
        template = write(template, names, as_leaf(value, read(template, names), path))
    return template


def gains(config, n: int) -> controllers.Gains:
    """The controller's gains of ``config`` for ``n`` joints."""
    return lower_into(config, "inputs.gains", controllers.default_gains(n))


def schedule(config) -> SlowSchedule:
    """When the slow loop collects and updates (no update without online learning)."""
    return lower_into(config, "schedule", slow_schedule())


def loop(config) -> LoopConfig:
    return LoopConfig(n_ticks=config.n_ticks)


def slow(config) -> SlowConfig:
    sched, upd, hz = config.schedule, config.update, config.run.control_hz
    capacity = round(sched.buffer_s * sched.buffer_hz)
    # held-out stretches of one second, shorter where the buffer holds fewer than
    # two of each cycle
    chunk = round(sched.buffer_hz)
    if upd.holdout:
        chunk = max(1, min(chunk, capacity // (2 * upd.holdout)))
    return SlowConfig(
        block_ticks=round(sched.block_s * hz),
        buffer_capacity=capacity,
        buffer_stride=round(hz / sched.buffer_hz),
        update=SlowUpdateConfig(
            steps=upd.steps,
            batch_size=upd.batch_size,
            holdout=upd.holdout,
            chunk=chunk,
            slope_tolerance=upd.slope_tolerance,
            target=upd.target,
            eval_batch=upd.eval_batch,
            rollouts_at_once=upd.rollouts_at_once,
            precision=upd.precision,
        ),
    )


def update_ticks(config) -> np.ndarray:
    """The ticks at which slow updates start (block ends before the run's end)."""
    ticks = schedule_ticks(config.slow_schedule(), 1.0 / config.run.control_hz)
    ticks = ScheduleTicks(*(np.asarray(x) for x in ticks))
    bt = config.slow().block_ticks
    ends = np.arange(bt, config.n_ticks, bt)
    return ends[update_due(ticks, ends)]
