"""From a scenario config to one compiled program and its batched inputs.

:func:`program` builds (and caches, per static key) the jitted, vmapped rollout
of a scenario; :func:`batch_inputs` turns a list of configs that share the static
key into stacked traced inputs. One call of the program runs all of them.

The plant's state at time 0 (``plants.reset``: one MJX forward pass) is computed by
its own compiled function, one per plant, which :func:`batch_inputs` calls: the
programs of one plant (PD and adaptive, with and without slow updates) then share
it instead of each compiling a forward pass of its own (on Baxter about half of
a program's trace and compile time).
"""

from __future__ import annotations

import dataclasses
import functools

import jax

from nacjax import _xla
from nacjax.experiments.common import ConfigError, stack_trees
from nacjax.experiments.fields import from_static_key, static_key
from nacjax.loops.fast import make_rollout
from nacjax.loops.slow import make_learning_rollout
from nacjax.plants import reset


def group_by_static(configs: list) -> dict[tuple, list[int]]:
    """Indices of ``configs`` grouped by their static key (one program per group)."""
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(configs):
        groups.setdefault(static_key(c), []).append(i)
    return groups


def _plant_key(key: tuple) -> tuple:
    """What of a static key makes the plant: the plant and run sections."""
    return tuple(item for item in key if item[0].startswith(("plant.", "run.")))


@functools.lru_cache(maxsize=16)
def _plant(plant_key: tuple, cls):
    """``(plant, reset_fn)``: the plant and its jitted, vmapped reset ``q0 -> PlantState``."""
    plant = from_static_key(cls, plant_key).make_plant()
    return plant, _xla.jit(jax.vmap(lambda q0: reset(plant, q0)))


def _holds_mjx(plant, controller) -> bool:
    """Whether the program holds MJX stages (the plant's physics or the controller's
    model), which need the MJX settings of :func:`nacjax._xla.jit`."""
    return plant.physics != "c" or getattr(controller.network, "uses_mjx", False)


@functools.lru_cache(maxsize=16)
def _program(key: tuple, cls, log: str, progress: bool):
    config = from_static_key(cls, key)  # traced fields at defaults: only statics matter
    plant, _ = _plant(_plant_key(key), cls)
    controller = config.make_controller(plant)
    # a model with nothing to learn (the exact model) runs the fast loop alone: its
    # systems I and II are one rollout
    if config.learning and getattr(controller.network, "learnable", True):
        online = dataclasses.replace(
            config.online(), log=log, metric_stride=config.metric_stride(), progress=progress
        )
        run = make_learning_rollout(plant, controller, config.loop(), online, batched=True)
        return plant, controller, _xla.jit(run, mjx=_holds_mjx(plant, controller))
    if log != "full":
        raise ConfigError(f"{config.name}: only learning scenarios have a block log")
    batch = make_rollout(plant, controller, config.loop(), batched=True)

    def run(inputs, schedule):
        del schedule
        carry, logs = batch(inputs)
        return carry, logs, None

    return plant, controller, _xla.jit(run, mjx=_holds_mjx(plant, controller))


def program(config, log: str = "full", progress: bool = False):
    """``(plant, controller, fn)``; ``fn(batched_inputs, batched_schedule)`` -> ``(carry, logs, updates)``.

    ``log='blocks'`` (learning scenarios): per-block error sums instead of the
    per-tick log (see :class:`nacjax.loops.slow.BlockLog`). ``progress``: the
    program prints the simulated time reached as it runs (learning scenarios).
    """
    return _program(static_key(config), type(config), log, progress)


def batch_inputs(configs: list):
    """Stacked ``(RolloutInputs, OnlineSchedule)`` of configs that share one program,
    with the plant's state at time 0 (``RolloutInputs.initial``) computed."""
    if len(group_by_static(configs)) != 1:
        raise ConfigError("batch_inputs needs configs with the same static fields")
    plant, reset_fn = _plant(_plant_key(static_key(configs[0])), type(configs[0]))
    pairs = [c.traced_inputs(plant) for c in configs]
    inputs = stack_trees([p[0] for p in pairs])
    return inputs.replace(initial=reset_fn(inputs.q0)), stack_trees([p[1] for p in pairs])


def run_configs(configs: list, progress: bool = False):
    """Run configs sharing a program as one batch: ``(plant, carry, logs, updates)``;
    ``progress``: the simulated time reached, on stderr (learning scenarios)."""
    plant, _, fn = program(configs[0], progress=progress)
    inputs, schedule = batch_inputs(configs)
    carry, logs, updates = fn(inputs, schedule)
    return plant, carry, logs, updates
