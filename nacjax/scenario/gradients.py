"""A scenario's closed loop as a differentiable function, and the checks of its gradient.

What gradient descent through the closed loop needs, whatever it descends on (the
gains, :mod:`nacjax.tuning`; the regressor's weights, :mod:`nacjax.training.closed_loop`):

* :func:`differentiable`: the scenario with its plant stepped by MJX (MuJoCo C has no
  derivatives); :func:`without_constraints` for the reverse mode.
* :func:`closed_loop_errors`: the :class:`Health` of a batch of rollouts (the paper's
  metric per rollout and joint), forward or reverse mode, the derivatives of the carried
  state cut every so many ticks if asked.
* :func:`gradient_check` (against central differences), :func:`tame` (a gradient Adam
  can take), :data:`GRAD_CHECK_WARNING` and :data:`FALLBACK_TRUNCATE_S` (the window a
  run takes where its full-horizon gradient fails the check).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from nacjax.loops.fast import make_rollout
from nacjax.loops.slow import make_slow_rollout
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.scenario import physics_for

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


GRAD_CHECK_WARNING = 0.1  # a larger relative error of the gradient check is reported
# the window a run without truncate_s takes when its full-horizon gradient fails the check
FALLBACK_TRUNCATE_S = 0.1

GRAD_CAP = 1e6


def tame(grad):
    """``grad`` scaled down, if need be, so that no component exceeds :data:`GRAD_CAP`:
    the same direction, and Adam's second moment (``grad²``) stays finite in float32.
    A gradient of 1e20 (an exploding tangent) would otherwise make that moment
    infinite and every later step zero, the run stalled without a word."""
    g = jnp.asarray(grad)
    return g / jnp.maximum(1.0, jnp.max(jnp.abs(g)) / GRAD_CAP)


def gradient_check(value, z, grad, n: int, step: float, seed: int, directions=None) -> dict:
    """``grad · v`` against central differences of ``value(z) -> float`` along ``n``
    random unit directions ``v`` of ``z`` (or the rows of ``directions``)."""
    rng = np.random.default_rng(seed)
    if directions is None:
        directions = rng.standard_normal((n, np.size(z)))
    rows = []
    for v in np.asarray(directions, dtype=np.float32):
        v = v / np.linalg.norm(v)
        fd = (float(value(z + step * v)) - float(value(z - step * v))) / (2 * step)
        rows.append({"autodiff": float(np.dot(np.asarray(grad), v)), "finite_difference": fd})
    rel = [
        abs(r["autodiff"] - r["finite_difference"])
        / max(abs(r["finite_difference"]), abs(r["autodiff"]), 1e-12)
        for r in rows
    ]
    return {
        "max_rel_error": max(rel) if rel else float("nan"),
        "n_checked": len(rows),
        "step": step,
        "directions": rows,
    }
