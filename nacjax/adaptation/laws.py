"""Adaptation laws for the output layer ``â``, as optax-style ``(init, update)`` pairs.

The paper's law (eq. 7) is ``â̇ = −P Yᵀ s``. A law here maps the running estimate
of ``â̇`` to a new one, so laws chain like optax transformations::

    law = chain(gradient_law(P=0.05), sigma_modification(0.01), projection(radius=50.0))
    state = law.init(a0)
    a_dot, state = law.update(jnp.zeros_like(a0), state, a_hat, signals, dt)

and :func:`adapt` takes one control step: ``â ← â + Δt · â̇`` (explicit Euler at
the control rate, with ``â̇`` evaluated at the start of the tick from that tick's
``Y`` and ``s``). Projection acts on that Euler step, so the estimate after the
step is inside the ball exactly.

Hyperparameters may be concrete numbers (validated when the law is built) or
traced arrays, so a batch of gain sets runs in one compiled program: build the
law inside the traced function from the batched values.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax.numpy as jnp
from flax import struct

from nacjax._tree import safe_norm, tree_where
from nacjax.adaptation.gains import check_gains, gain
from nacjax.adaptation.registry import register_law

# the paper's adaptation gain for Baxter (the law's and the scenarios' default)
PAPER_P = 0.05


class AdaptationLaw(NamedTuple):
    """``init(a0) -> state``; ``update(a_dot, state, a_hat, signals, dt) -> (a_dot, state)``."""

    init: Callable
    update: Callable


class EmptyState(NamedTuple):
    """State of a law that keeps none."""


class AnchorState(NamedTuple):
    """The initial estimate ``a0``, which σ-modification and projection pull toward."""

    a0: jnp.ndarray


def apply_gain(P, x):
    """``P x`` for a scalar, diagonal (vector) or full-matrix ``P``."""
    P = jnp.asarray(P)
    return P @ x if P.ndim == 2 else P * x


def inverse_gain_quadratic(P, x):
    """``xᵀ P⁻¹ x`` for a scalar, diagonal or full-matrix ``P``."""
    P = jnp.asarray(P)
    if P.ndim == 2:
        return x @ jnp.linalg.solve(P, x)
    return jnp.sum(x * x / P)


@struct.dataclass
class GradientGains:
    """The paper's law's gain ``P`` (:func:`gradient_law`)."""

    P: jnp.ndarray = gain(PAPER_P, matrix=True)


def gradient_law(P) -> AdaptationLaw:
    """The paper's law, ``â̇ = −P Yᵀ s`` (eq. 7).

    Args:
      P: adaptation gain: a scalar > 0, a positive ``(N,)`` diagonal, or a symmetric
        positive-definite ``(N, N)`` matrix. The paper's Baxter value is 0.05.

    Returns:
      An :class:`AdaptationLaw` that ignores the incoming ``a_dot`` (it is the
      first link of a chain) and returns ``−P Yᵀ s``.
    """
    check_gains(GradientGains(P=P))

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        del a_dot, a_hat, dt
        return -apply_gain(P, signals.Y.T @ signals.s), state

    return AdaptationLaw(init, update)


register_law("gradient", GradientGains, lambda g: gradient_law(g.P), base=True)


@struct.dataclass
class SigmaGains:
    """σ-modification's leak rate (1/s, :func:`sigma_modification`)."""

    sigma: jnp.ndarray = gain(0.0)


def sigma_modification(sigma) -> AdaptationLaw:
    """σ-modification: ``â̇ ← â̇ − σ (â − a0)``, a leak toward the initial estimate
    that bounds ``â`` under persistent disturbances (Ioannou & Kokotovic).

    Args:
      sigma: leak rate, 1/s, >= 0.
    """
    check_gains(SigmaGains(sigma=sigma))

    def init(a0):
        return AnchorState(a0=jnp.asarray(a0))

    def update(a_dot, state, a_hat, signals, dt):
        return a_dot - sigma * (a_hat - state.a0), state

    return AdaptationLaw(init, update)


register_law("sigma", SigmaGains, lambda g: sigma_modification(g.sigma))


@struct.dataclass
class DeadZoneGains:
    """The dead zone's width in ``‖s‖`` (rad/s, :func:`dead_zone`)."""

    dead_zone: jnp.ndarray = gain(0.0, what="dead-zone width")


def dead_zone(width) -> AdaptationLaw:
    """Dead zone: no adaptation while ``‖s‖₂ <= width``, so noise and small
    modelling errors cannot make ``â`` drift.

    Args:
      width: rad/s, >= 0.
    """
    check_gains(DeadZoneGains(dead_zone=width))

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        return jnp.where(safe_norm(signals.s) <= width, jnp.zeros_like(a_dot), a_dot), state

    return AdaptationLaw(init, update)


register_law("dead_zone", DeadZoneGains, lambda g: dead_zone(g.dead_zone))


@struct.dataclass
class ProjectionGains:
    """The projection's radius (:func:`projection`)."""

    radius: jnp.ndarray = gain(1e3, positive=True, what="projection radius")


def projection(radius) -> AdaptationLaw:
    """Parameter projection onto the ball ``‖â − a0‖₂ <= radius``.

    The Euler step ``â + Δt â̇`` is projected onto the ball and ``â̇`` replaced by
    the step that reaches the projected point, so ``â`` never leaves the ball.

    Args:
      radius: > 0, in the units of ``a``.
    """
    check_gains(ProjectionGains(radius=radius))

    def init(a0):
        return AnchorState(a0=jnp.asarray(a0))

    def update(a_dot, state, a_hat, signals, dt):
        target = a_hat + dt * a_dot - state.a0
        norm = safe_norm(target)
        scale = jnp.where(norm > radius, radius / jnp.maximum(norm, 1e-30), 1.0)
        return (state.a0 + scale * target - a_hat) / dt, state

    return AdaptationLaw(init, update)


register_law("projection", ProjectionGains, lambda g: projection(g.radius), last=True)


@struct.dataclass
class NormalisedGains:
    """The normalisation's weight ``γ`` (:func:`normalised`)."""

    gamma: jnp.ndarray = gain(1.0, what="normalisation gamma")


def normalised(gamma) -> AdaptationLaw:
    """Normalisation by the regressor's size: ``â̇ ← â̇ / (1 + γ ‖Y‖²_F)``, the
    normalised gradient law of Ioannou & Sun (*Robust Adaptive Control*, 1996, §4.3).

    The paper's law moves the command through ``Y Δâ = −Δt P Y Yᵀ s``: its rate on
    joint ``i`` is ``P ‖Y_i‖²``, so a given ``P`` means another rate for every network
    (and one Euler step at the control rate is stable only while that rate stays well
    below the inverse of the loop's fastest time constant). Normalised, the rate is
    ``P ‖Y_i‖² / (1 + γ ‖Y‖²_F) < P / γ`` whatever the network's scale: ``P / γ`` bounds
    it, and ``γ = 1`` keeps ``P`` the largest rate in 1/s.

    Args:
      gamma: >= 0 (0: the law unchanged).
    """
    check_gains(NormalisedGains(gamma=gamma))

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        return a_dot / (1.0 + gamma * jnp.sum(jnp.square(signals.Y))), state

    return AdaptationLaw(init, update)


register_law("normalised", NormalisedGains, lambda g: normalised(g.gamma))


def prediction_error(signals, a_hat):
    """``ε = W â − y``: the regressor at the measured motion predicting the command that
    produced it (``signals.W``, ``signals.y``; :func:`~nacjax.controllers.neural_adaptive`
    computes them for a law that asks)."""
    return signals.W @ a_hat - signals.y


@struct.dataclass
class CompositeGains:
    """The composite term's gain ``P`` (:func:`gradient_law`'s) and its weight ``κ``
    (:func:`composite`)."""

    P: jnp.ndarray = gain(PAPER_P, matrix=True)
    composite: jnp.ndarray = gain(1.0, what="composite weight")


def composite(P, weight) -> AdaptationLaw:
    """Composite adaptation with a fixed gain: ``â̇ ← â̇ − κ P Wᵀ ε``, the tracking
    error's gradient plus the prediction error's (:func:`prediction_error`), so that
    ``â`` also learns from how well it predicts the command the plant needed. This is
    the gradient form of Slotine & Li's composite law (1989); theirs, with the gain
    ``P(t)`` of least squares and bounded-gain forgetting, is the base law
    ``'composite_ls'`` (:mod:`nacjax.adaptation.least_squares`).

    Args:
      P: the adaptation gain of :func:`gradient_law`.
      weight: ``κ`` (>= 0; 0: the law unchanged), 1/rad² in the command's units.
    """
    check_gains(CompositeGains(P=P, composite=weight))

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        eps = prediction_error(signals, a_hat)
        return a_dot - weight * apply_gain(P, signals.W.T @ eps), state

    return AdaptationLaw(init, update)


register_law("composite", CompositeGains, lambda g: composite(g.P, g.composite), predicts=True)


@struct.dataclass
class TailGainGains:
    """The last columns' own gain (:func:`tail_gain`)."""

    P_tail: jnp.ndarray = gain(PAPER_P, positive=True, what="tail gain P_tail")


def tail_gain(P_tail) -> AdaptationLaw:
    """The last ``n`` parameters (one per joint, ``n`` the joints: the spring columns of
    ``'rigid-body-plus'``) adapted by the gradient law at a gain of their own:
    ``â̇_i = −P_tail (Yᵀ s)_i`` for those, whatever the law before gave them. After the
    gradient law the gain is ``diag(P, …, P, P_tail, …, P_tail)``, a positive diagonal,
    so the Lyapunov function ``½ sᵀ M s + ½ ãᵀ Γ⁻¹ ã`` of the gradient law with that
    ``Γ`` holds as before. A gain of its own, not a multiple of ``P``: tuned one knob at a
    time, the two rates then do not move each other.

    Args:
      P_tail: > 0.
    """
    check_gains(TailGainGains(P_tail=P_tail))

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        n = signals.s.shape[-1]
        tail = -P_tail * (signals.Y[:, -n:].T @ signals.s)
        return a_dot.at[-n:].set(tail), state

    return AdaptationLaw(init, update)


register_law("tail_gain", TailGainGains, lambda g: tail_gain(g.P_tail))


def chain(*laws: AdaptationLaw) -> AdaptationLaw:
    """Compose laws left to right, as ``optax.chain``."""

    def init(a0):
        return tuple(law.init(a0) for law in laws)

    def update(a_dot, state, a_hat, signals, dt):
        new_state = []
        for law, s in zip(laws, state, strict=True):
            a_dot, s = law.update(a_dot, s, a_hat, signals, dt)
            new_state.append(s)
        return a_dot, tuple(new_state)

    return AdaptationLaw(init, update)


def adapt(law: AdaptationLaw, state, a_hat, signals, dt, active=True):
    """One control step of adaptation: ``â ← â + Δt â̇`` where ``active``.

    Returns:
      ``(a_hat, state, a_dot)``.
    """
    a_dot, new_state = law.update(jnp.zeros_like(a_hat), state, a_hat, signals, dt)
    a_dot = jnp.where(active, a_dot, jnp.zeros_like(a_dot))
    new_state = tree_where(active, new_state, state)
    return a_hat + dt * a_dot, new_state, a_dot
