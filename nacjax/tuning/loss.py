"""The closed loop as a differentiable function of the tuned fields.

``closed_loop_loss(config, space, mode)`` gives a pure ``loss(z, inputs, schedule) ->
(loss, Health)``: the scenario's rollouts (fast loop, and the slow loop with its
updates where the scenario learns online) with the tuned fields set to ``exp(z)``,
and the paper's metric, the Frobenius norm of the tracking error at the metric rate
over the whole run, averaged over the batch of trajectories.

Two ways to differentiate it (:func:`value_and_grad`):

* ``'forward'``: ``jax.jvp`` along every coordinate of ``z`` at once (``vmap``), i.e.
  one tangent rollout per tuned number. Runs through MJX's constraint solver as it
  is (its ``while_loop`` has a forward-mode rule).
* ``'reverse'``: ``jax.value_and_grad`` with each tick and each slow-loop block under
  ``jax.checkpoint``. MJX's solver loop has no reverse-mode rule for more than one
  iteration, so this mode runs the plant with ``opt.iterations = 1``: one Newton step,
  exact while no joint limit is active (the cost is then quadratic); the rollouts
  reported (train, held-out) always use the plant as configured.

Either way the plant is MJX's: a config goes through :func:`differentiable` first
(``run.physics='auto'`` becomes ``'mjx'``; MuJoCo C has no derivatives).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from nacjax.loops.fast import make_rollout
from nacjax.loops.slow import make_slow_rollout

MODES = ("forward", "reverse")


class Health(NamedTuple):
    """Per rollout: ``frobenius`` (the metric), ``max_abs_error`` (rad), ``finite``, and
    ``per_joint`` ``(n,)``: each joint's ℓ2 error at the metric rate (its square summed
    over joints is ``frobenius²``)."""

    frobenius: jnp.ndarray
    max_abs_error: jnp.ndarray
    finite: jnp.ndarray
    per_joint: jnp.ndarray


def differentiable(config):
    """``config`` with its plant stepped by MJX (``run.physics='mjx'``); one set to
    ``'c'`` is refused."""
    from nacjax.scenario import ConfigError, with_overrides

    if config.run.physics == "c":
        raise ConfigError(
            f"{config.name}: gradients run through MJX, MuJoCo C has none: "
            "run.physics must be 'mjx' or 'auto' to tune"
        )
    return with_overrides(config, {"run.physics": "mjx"})


def without_constraints(plant):
    """``plant`` with MuJoCo's constraints off (``mjDSBL_CONSTRAINT``): no joint-limit
    rows, so MJX skips its solver (whose ``while_loop`` has no reverse-mode rule)."""
    import mujoco

    model = plant.model
    flags = model.opt.disableflags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return plant.replace(model=model.replace(opt=model.opt.replace(disableflags=flags)))


def closed_loop_errors(
    config, mode: str = "forward", truncate_ticks: int = 0, truncate_law_ticks: int | None = None
):
    """``(plant, errors)``; ``errors(inputs, schedule) -> Health`` of a batch of rollouts
    of ``config`` (leading batch axis on every input leaf); ``truncate_ticks``: the
    derivatives of the carried state are cut every this many ticks, the controller's
    every ``truncate_law_ticks`` if given (:class:`~nacjax.loops.fast.LoopConfig`; the
    values are unchanged). The plant is
    MJX's (:func:`differentiable`); inputs built for a MuJoCo C plant (``run.physics``
    ``'auto'`` on a CPU) carry a state at time 0 of that path, so the rollouts then
    reset their own."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    from nacjax.scenario.scenario import physics_for

    mjx_config = differentiable(config)
    plant = mjx_config.make_plant()
    resets_itself = mode == "reverse" or physics_for(config.run.physics, plant) != "mjx"
    config = mjx_config
    if mode == "reverse":
        plant = without_constraints(plant)
    controller = config.make_controller(plant)
    loop = dataclasses.replace(
        config.loop(),
        remat=mode == "reverse",
        truncate_ticks=int(truncate_ticks),
        truncate_law_ticks=truncate_law_ticks,
    )
    stride = config.metric_stride()

    def own_reset(inputs):
        # the reverse mode's plant has no constraint rows, so not the state at t = 0
        # that batch_inputs computed for the plant as configured: it resets its own
        return inputs.replace(initial=None) if resets_itself else inputs

    if config.slow_loop:
        slow_cfg = dataclasses.replace(config.slow(), log="blocks", metric_stride=stride)
        rollout = make_slow_rollout(plant, controller, loop, slow_cfg, batched=True)

        def errors(inputs, schedule):
            _, blocks, _ = rollout(own_reset(inputs), schedule)
            return Health(
                frobenius=jnp.sqrt(jnp.sum(blocks.e_sq, axis=(1, 2))),
                max_abs_error=jnp.max(blocks.e_abs_max, axis=(1, 2)),
                finite=jnp.all(blocks.finite, axis=1),
                per_joint=jnp.sqrt(jnp.sum(blocks.e_sq, axis=1)),
            )

    else:
        rollout = make_rollout(plant, controller, loop, batched=True)

        def errors(inputs, schedule):
            del schedule
            _, log = rollout(own_reset(inputs))
            e = log.e[:, ::stride]  # the ticks of config.samples
            return Health(
                frobenius=jnp.sqrt(jnp.sum(jnp.square(e), axis=(1, 2))),
                max_abs_error=jnp.max(jnp.abs(log.e), axis=(1, 2)),
                finite=jnp.all(jnp.isfinite(log.e), axis=(1, 2))
                & jnp.all(jnp.isfinite(log.theta_m), axis=(1, 2)),
                per_joint=jnp.sqrt(jnp.sum(jnp.square(e), axis=1)),
            )

    return plant, errors


def closed_loop_loss(
    config,
    space,
    mode: str = "forward",
    truncate_ticks: int = 0,
    truncate_law_ticks: int | None = None,
):
    """``(plant, loss)``; ``loss(z, inputs, schedule) -> (mean Frobenius, Health)``."""
    plant, errors = closed_loop_errors(config, mode, truncate_ticks, truncate_law_ticks)

    def loss(z, inputs, schedule):
        inputs, schedule = jax.vmap(lambda i, s: space.write(i, s, z))(inputs, schedule)
        health = errors(inputs, schedule)
        return jnp.mean(health.frobenius), health

    return plant, loss


def value_and_grad(loss, mode: str = "forward"):
    """``f(z, *args) -> ((loss, aux), gradient)`` of ``loss(z, *args) -> (loss, aux)``."""
    if mode == "reverse":
        return jax.value_and_grad(loss, has_aux=True)
    if mode != "forward":
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")

    def forward(z, *args):
        def along(v):
            return jax.jvp(lambda x: loss(x, *args), (z,), (v,), has_aux=True)

        # one tangent per coordinate of z, all under one vmap (the primal is the same
        # in every lane)
        values, slopes, aux = jax.vmap(along)(jnp.eye(z.size, dtype=z.dtype))
        return (values[0], jax.tree_util.tree_map(lambda x: x[0], aux)), slopes

    return forward
