"""From a scenario config to one compiled program and its batched inputs.

:func:`program` builds (and caches, per static key) the jitted, vmapped rollout
of a scenario; :func:`batch_inputs` turns a list of configs that share the static
key into batched traced inputs. One call of the program runs all of them.

The plant's state at time 0 (``plants.reset``: one MJX forward pass) is computed by
its own compiled function, one per plant, which :func:`batch_inputs` calls: the
programs of one plant (PD and adaptive, with and without slow updates) then share
it instead of each compiling a forward pass of its own (on Baxter about half of
a program's trace and compile time), once per distinct initial position of a batch,
padded to a power of two (not once per batch size: on 2 CPU cores Baxter's MJX reset
takes 3.5-4.3 s to compile).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, progress
from nacjax.loops.fast import make_rollout
from nacjax.loops.slow import make_slow_rollout
from nacjax.plants import reset
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import static_key


def group_by_static(configs: list) -> dict[tuple, list[int]]:
    """Indices of ``configs`` grouped by their static key (one program per group)."""
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(configs):
        groups.setdefault(static_key(c), []).append(i)
    return groups


def _plant_key(key: tuple) -> tuple:
    """What of a static key makes the plant: the plant and run sections."""
    return tuple(item for item in key if item[0].startswith(("plant.", "run.")))


def _cached(cache: dict, key, make):
    """``cache[key]``, made by ``make()`` the first time; the 16 made last are kept."""
    if key not in cache:
        cache[key] = make()
        while len(cache) > 16:
            cache.pop(next(iter(cache)))
    return cache[key]


_PLANTS: dict = {}  # (plant key, class) -> (plant, reset_fn)
_PROGRAMS: dict = {}  # (static key, class, log, reports time) -> (plant, controller, fn)


def _plant(config, key: tuple):
    """``(plant, reset_fn)`` of ``config`` (``key``: its static key): the plant and its
    jitted, vmapped reset ``q0 -> PlantState``, one per plant (its plant and run
    fields), made from the first config that needs it."""

    def make():
        plant = config.make_plant()
        return plant, _xla.jit(jax.vmap(lambda q0: reset(plant, q0)))

    return _cached(_PLANTS, (_plant_key(key), type(config)), make)


def _holds_mjx(plant, controller) -> bool:
    """Whether the program holds MJX stages (the plant's physics or the controller's
    model), which need the MJX settings of :func:`nacjax._xla.jit`."""
    return plant.physics != "c" or getattr(controller.network, "uses_mjx", False)


def _make_program(config, key: tuple, log: str, report_time: bool):
    """The program of ``config``'s static fields (its traced ones do not shape it);
    ``report_time``: a learning program prints the simulated time it reaches."""
    plant, _ = _plant(config, key)
    controller = config.make_controller(plant)
    # a controller with nothing to learn (PD, the exact model, the rigid-body regressor)
    # runs the fast loop alone: its systems I and II are one rollout
    learns = controller.network is not None and getattr(controller.network, "learnable", True)
    if config.slow_loop and learns:
        slow_cfg = dataclasses.replace(
            config.slow(), log=log, metric_stride=config.metric_stride(), progress=report_time
        )
        run = make_slow_rollout(plant, controller, config.loop(), slow_cfg, batched=True)
        return plant, controller, _xla.jit(run, mjx=_holds_mjx(plant, controller))
    if log != "full":
        raise ConfigError(f"{config.name}: only learning scenarios have a block log")
    batch = make_rollout(plant, controller, config.loop(), batched=True)

    def run(inputs, schedule):
        del schedule
        carry, logs = batch(inputs)
        return carry, logs, None

    return plant, controller, _xla.jit(run, mjx=_holds_mjx(plant, controller))


def program(config, log: str = "full"):
    """``(plant, controller, fn)``; ``fn(batched_inputs, batched_schedule)`` -> ``(carry, logs, updates)``.

    One program per static key: configs that differ in traced fields alone share it.
    ``log='blocks'`` (learning scenarios): per-block error sums instead of the
    per-tick log (see :class:`nacjax.loops.slow.BlockLog`). Made inside
    :func:`nacjax.progress.live`, a learning program prints the simulated time reached
    as it runs.
    """
    key = static_key(config)
    report_time = progress.in_programs()
    return _cached(
        _PROGRAMS,
        (key, type(config), log, report_time),
        lambda: _make_program(config, key, log, report_time),
    )


def batch_inputs(configs: list):
    """Stacked ``(RolloutInputs, SlowSchedule)`` of configs that share one program,
    with the plant's state at time 0 (``RolloutInputs.initial``) computed.

    Each part of the inputs (:attr:`Scenario.input_reads`: the reference, the
    variation, the gains, the schedule) is built once per distinct value of the
    sections it reads, on the host (on a GPU, thousands of small arrays built on the
    device cost a dispatch and a copy back each), and the batch gathered from those
    rows (a scenario may build a part's rows at once: :meth:`Scenario.input_parts`,
    Baxter's references); the network's weights (static fields: one value for the batch) are
    broadcast, and the noise keys of every ``run.seed`` come from one vectorised call.
    The batch is sent in one transfer (nothing compiled for a new batch size).
    """
    groups = group_by_static(configs)
    if len(groups) != 1:
        raise ConfigError("batch_inputs needs configs with the same static fields")
    first, n = configs[0], len(configs)
    plant, reset_fn = _plant(first, next(iter(groups)))
    with jax.default_device(jax.local_devices(backend="cpu")[0]):
        template, _ = first.traced_inputs(plant)
        distinct = {
            part: _distinct_rows(
                configs, sections, lambda cs, p=part: first.input_parts(p, cs, plant)
            )
            for part, sections in first.input_reads.items()
        }
        parts = {part: _gather(*d) for part, d in distinct.items()}
        seeds, rows = _distinct_rows(
            configs, ("run",), lambda cs: np.asarray([c.run.seed for c in cs])
        )
        keys = _gather(np.asarray(_seed_keys(seeds)), rows)
    (ref, q0), variation, (gains, adapt_on) = (
        parts[p] for p in ("reference", "variation", "gains")
    )
    one = jax.tree_util.tree_map(np.asarray, (template.net, template.a_true))
    net, a_true = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (n, *x.shape)), one)
    inputs = template.replace(
        gains=gains,
        variation=variation,
        reference=ref,
        net=net,
        adapt_on_time=np.asarray(adapt_on, np.float32),
        q0=np.asarray(q0, np.float32),
        key=keys,
        a_true=a_true,
    )
    inputs, schedule = jax.device_put((inputs, parts["schedule"]))
    (_, q0_distinct), rows = distinct["reference"]
    return inputs.replace(initial=_initial(reset_fn, q0_distinct, rows)), schedule


def _initial(reset_fn, q0, rows: np.ndarray):
    """The plant's state at time 0 of every rollout: ``reset_fn`` of each distinct initial
    position ``q0`` ``(m, n)``, padded to a power of two rows (the reset, MJX's forward
    pass, compiles once per such size, not once per batch size), taken into the batch
    by one small program."""
    q0 = np.asarray(q0, np.float32)
    m = len(q0)
    size = 1 << (m - 1).bit_length()
    padded = np.concatenate([q0, np.broadcast_to(q0[:1], (size - m, *q0.shape[1:]))])
    return _take(reset_fn(jax.device_put(padded)), jax.device_put(rows.astype(np.int32)))


@jax.jit
def _take(tree, rows):
    return jax.tree_util.tree_map(lambda x: x[rows], tree)


def _distinct_rows(configs: list, sections: tuple, build):
    """``(stacked, rows)``: ``build(distinct)`` of the first config of every distinct
    value of ``sections`` (a tree of NumPy arrays with a leading axis, one row each),
    and each config's row in it."""
    first: dict = {}
    rows = np.fromiter(
        (
            first.setdefault(tuple(getattr(c, s) for s in sections), (len(first), c))[0]
            for c in configs
        ),
        dtype=np.int64,
        count=len(configs),
    )
    return build([c for _, c in first.values()]), rows


def _gather(stacked, rows: np.ndarray):
    """The batch of ``stacked``'s rows ``rows`` (NumPy; one row: broadcast, not copied)."""
    if np.array_equal(rows, np.arange(len(rows))):
        return stacked
    if not rows.any():
        n = len(rows)
        return jax.tree_util.tree_map(lambda x: np.broadcast_to(x[0], (n, *x.shape[1:])), stacked)
    return jax.tree_util.tree_map(lambda x: x[rows], stacked)


def _seed_keys(seeds: np.ndarray):
    """``jax.random.PRNGKey(s)`` of every seed, one vectorised call where they fit int32."""
    seeds = np.asarray(seeds)
    info = np.iinfo(np.int32)
    if seeds.min() >= info.min and seeds.max() <= info.max:
        return jax.vmap(jax.random.PRNGKey)(jnp.asarray(seeds, jnp.int32))
    return np.stack([np.asarray(jax.random.PRNGKey(int(s))) for s in seeds])


def run_configs(configs: list):
    """Run configs sharing a program as one batch: ``(plant, carry, logs, updates)``;
    inside :func:`nacjax.progress.live`, the simulated time reached, on stderr
    (learning scenarios)."""
    plant, _, fn = program(configs[0])
    inputs, schedule = batch_inputs(configs)
    carry, logs, updates = fn(inputs, schedule)
    return plant, carry, logs, updates
