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
(``run.physics='auto'`` becomes ``'mjx'``; MuJoCo C has no derivatives). The rollouts'
errors (:func:`closed_loop_errors`, :class:`Health`) are the scenario layer's
(:mod:`nacjax.scenario.gradients`), shared with the closed-loop training.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from nacjax.scenario.gradients import (  # noqa: F401  (the tuning's names, kept here)
    MODES,
    Health,
    closed_loop_errors,
    differentiable,
    without_constraints,
)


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
