"""What closed-loop training descends on: its settings, the ensemble of scenarios it
draws, and the problem (the batched training and held-out inputs, the compiled
gradient step and the held-out error) over a flat vector of the regressor's weights.
The run itself (the descent, its checkpoints and report) is
:mod:`nacjax.training.closed_loop`.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from nacjax import _xla
from nacjax.scenario import randomize
from nacjax.scenario.common import ConfigError, load_network
from nacjax.scenario.fields import paths, with_overrides
from nacjax.scenario.gradients import closed_loop_errors, differentiable, gradient_check
from nacjax.scenario.program import batch_inputs

TRAIN_SEED = 1000  # training rollouts draw seeds from here on
HELDOUT_SEED = 20_000  # held-out ones from here on (never trained on)


LOSSES = ("frobenius", "per-joint")


class ClosedLoopError(ValueError):
    """A closed-loop training run that cannot start or cannot go on."""


@dataclasses.dataclass(frozen=True)
class ClosedLoopConfig:
    """How to train through the closed loop.

    Attributes:
      iterations: gradient steps (at most).
      learning_rate: Adam's step on the regressor's weights.
      n_train: training rollouts (each its own reference and plant draw).
      n_heldout: held-out rollouts (seeds never trained on).
      duration_s: each rollout's length (s).
      truncate_s: the window after which the carried state's derivatives are cut, in
        seconds; 0 means the full horizon (or the fallback window,
        ``FALLBACK_TRUNCATE_S`` of :mod:`nacjax.scenario.gradients`, where that
        gradient fails the check).
      eval_every: held-out error every this many iterations.
      patience: stop after this many held-out evaluations without a new best (0: never).
      grad_check: random directions of the finite-difference check at the start.
      fd_step: its step along a unit direction of the weights.
      payload_kg: training payloads ``U(lo, hi)`` (where the scenario has a payload).
      friction_scale: joint friction times ``U(lo, hi)`` from the start.
      stiffness_scale: spring stiffness times ``U(lo, hi)``.
      gap: reality-gap size (link masses, centres of mass, inertias within ``±gap``;
        a draw per rollout seed).
      seed: the training seeds start at :data:`TRAIN_SEED` + ``seed``.
      loss: ``'frobenius'``: the mean over rollouts of the Frobenius norm over all joints
        (a joint may get worse where others gain more); ``'per-joint'``: the mean over
        rollouts and joints of each joint's ℓ2 error relative to the starting network's
        on the same rollout, so every joint counts alike.
    """

    iterations: int = 150
    learning_rate: float = 3e-5
    n_train: int = 32
    n_heldout: int = 16
    duration_s: float = 4.0
    truncate_s: float = 0.0
    eval_every: int = 5
    patience: int = 4
    grad_check: int = 3
    fd_step: float = 1e-3
    payload_kg: tuple[float, float] = (0.0, 1.5)
    friction_scale: tuple[float, float] = (1.0, 2.0)
    stiffness_scale: tuple[float, float] = (0.85, 1.0)
    gap: float = 0.2
    seed: int = 0
    loss: str = "frobenius"

    def __post_init__(self):
        if self.loss not in LOSSES:
            raise ClosedLoopError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        for name in ("iterations", "n_train", "n_heldout", "eval_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ClosedLoopError(f"{name} must be an integer >= 1, got {v!r}")
        for name in ("patience", "grad_check"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 0:
                raise ClosedLoopError(f"{name} must be an integer >= 0, got {v!r}")
        if not (self.learning_rate > 0 and self.fd_step > 0 and self.duration_s > 0):
            raise ClosedLoopError("learning_rate, fd_step and duration_s must be > 0")
        if not (self.truncate_s >= 0 and math.isfinite(self.truncate_s)):
            raise ClosedLoopError(f"truncate_s must be >= 0, got {self.truncate_s!r}")
        for name in ("payload_kg", "friction_scale", "stiffness_scale"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi) or (name != "payload_kg" and lo <= 0):
                raise ClosedLoopError(f"{name} must be a range 0 < lo <= hi, got {(lo, hi)}")
        if not (0 <= self.gap < 1):
            raise ClosedLoopError(f"gap must be in [0, 1), got {self.gap}")


def ensemble(config, seeds, cl: ClosedLoopConfig) -> list:
    """``config`` once per seed: the seed draws the reference (``reference.seed``), the
    sensor noise, and the plant: payload (attached at a random time), friction and
    stiffness scales, and the reality gap's draw (``plant.gap_seed``)."""
    known = set(paths(config))
    return [
        with_overrides(
            config,
            randomize.draw(
                s,
                known,
                cl.duration_s,
                payload_kg=cl.payload_kg,
                friction_scale=cl.friction_scale,
                stiffness_scale=cl.stiffness_scale,
                gap_size=cl.gap,
            ),
        )
        for s in seeds
    ]


def trained_scenario(config, cl: ClosedLoopConfig):
    """The scenario as trained: MJX physics, ``duration_s``, no slow loop."""
    if config.controller.kind != "adaptive":
        raise ClosedLoopError(f"{config.name}: closed-loop training needs the adaptive controller")
    if config.slow_loop:
        raise ClosedLoopError(
            f"{config.name} learns online (a slow loop): closed-loop training runs the fast "
            "loop alone; take a scenario without online learning (baxter-exp1)"
        )
    if "reference.seed" not in set(paths(config)):
        raise ClosedLoopError(f"{config.name} has no reference.seed to draw references from")
    try:
        config = with_overrides(differentiable(config), {"run.duration_s": cl.duration_s})
    except ConfigError as err:
        raise ClosedLoopError(str(err)) from None
    net, params = load_network(config.controller.network)
    if not hasattr(net, "module"):
        raise ClosedLoopError(
            f"controller.network {config.controller.network!r} is not a trained regressor"
        )
    return config, net, params


def with_weights(inputs, weights):
    """``inputs`` (a batch) with every rollout's regressor weights set to ``weights``."""
    batch = np.shape(inputs.q0)[0]
    tiled = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch, *x.shape)), weights)
    regressor = {**inputs.net.regressor, "weights": tiled}
    return inputs.replace(net=inputs.net.replace(regressor=regressor))


class Problem:
    """The batched training and held-out inputs, the compiled gradient step and the
    held-out error (the plant as configured), over a flat vector of the weights."""

    def __init__(self, config, cl: ClosedLoopConfig, weights, truncate_s: float):
        self.config, self.loss = config, cl.loss
        self.z0, self.unravel = ravel_pytree(weights)
        seeds = range(TRAIN_SEED + cl.seed, TRAIN_SEED + cl.seed + cl.n_train)
        self.train = batch_inputs(ensemble(config, seeds, cl))
        held = range(HELDOUT_SEED + cl.seed, HELDOUT_SEED + cl.seed + cl.n_heldout)
        self.held = batch_inputs(ensemble(config, held, cl))
        _, true_errors = closed_loop_errors(config, "forward")

        def held_out(z, inputs, schedule):
            return true_errors(with_weights(inputs, self.unravel(z)), schedule)

        self.evaluate = _xla.jit(held_out)
        # per-joint: the held-out rollouts judged as the training ones, each joint
        # relative to the starting weights' error on it
        self.held_scale = (
            None
            if cl.loss == "frobenius"
            else np.maximum(np.asarray(self.evaluate(self.z0, *self.held).per_joint), 1e-6)
        )
        self.truncate(truncate_s)

    def truncate(self, truncate_s: float) -> None:
        """The gradient step with the carried state's derivatives cut every
        ``truncate_s`` (0: never); the held-out program is kept."""
        ticks = round(truncate_s * self.config.run.control_hz)
        if truncate_s and ticks < 1:
            raise ClosedLoopError(f"truncate_s = {truncate_s} s is shorter than one control tick")
        _, grad_errors = closed_loop_errors(self.config, "reverse", ticks)

        def loss(z, scale, inputs, schedule):
            health = grad_errors(with_weights(inputs, self.unravel(z)), schedule)
            if self.loss == "frobenius":
                return jnp.mean(health.frobenius), health
            return jnp.mean(health.per_joint / scale), health

        step = _xla.jit(jax.value_and_grad(loss, has_aux=True))
        scale = None
        if self.loss == "per-joint":
            # each joint's error on each training rollout with the starting weights,
            # from the same compiled step; a host array both times (the step's output is
            # placed on a device: passed back as it is, the program would compile again)
            ones = np.ones(np.shape(self.train[0].q0), np.float32)  # (rollouts, joints)
            per_joint = step(self.z0, ones, *self.train)[0][1].per_joint
            scale = np.maximum(np.asarray(per_joint), np.float32(1e-6))
        self.step = lambda z, inputs, schedule: step(z, scale, inputs, schedule)
        self.truncate_s = truncate_s

    def value(self, z) -> float:
        """The training loss at ``z`` (from the compiled gradient step)."""
        return float(self.step(z, *self.train)[0][0])

    def check(self, cl: ClosedLoopConfig, grad) -> dict:
        """``grad`` at the start against central differences (``cl.grad_check``
        directions)."""
        return gradient_check(self.value, self.z0, grad, cl.grad_check, cl.fd_step, cl.seed)

    def held_out(self, z) -> dict:
        """The held-out rollouts' error at ``z``: ``mean`` (what is judged), the mean
        ``frobenius``, the mean ``per_joint`` error and whether all are ``finite``."""
        h = self.evaluate(z, *self.held)
        fro = np.asarray(h.frobenius, np.float64)
        per_joint = np.asarray(h.per_joint, np.float64)
        judged = fro if self.held_scale is None else np.mean(per_joint / self.held_scale, axis=1)
        return {
            "mean": float(np.mean(judged)),
            "frobenius": float(np.mean(fro)),
            "per_joint": np.mean(per_joint, axis=0).tolist(),
            "finite": bool(np.all(np.asarray(h.finite))),
        }
