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
import numpy as np

from nacjax._tree import safe_norm, tree_where


class AdaptationLaw(NamedTuple):
    """``init(a0) -> state``; ``update(a_dot, state, a_hat, signals, dt) -> (a_dot, state)``."""

    init: Callable
    update: Callable


class EmptyState(NamedTuple):
    """State of a law that keeps none."""


class AnchorState(NamedTuple):
    """The initial estimate ``a0``, which σ-modification and projection pull toward."""

    a0: jnp.ndarray


def _concrete(x):
    try:
        return np.asarray(x, dtype=np.float64)
    except Exception:  # a tracer
        return None


def check_gain_matrix(P, n_features: int | None = None) -> None:
    """Reject a non-positive scalar, a non-symmetric or non-positive-definite matrix."""
    p = _concrete(P)
    if p is None:
        return
    if not np.all(np.isfinite(p)):
        raise ValueError(f"adaptation gain P must be finite, got {p}")
    if p.ndim == 0:
        if p <= 0:
            raise ValueError(f"adaptation gain P must be > 0, got {float(p)}")
        return
    if p.ndim == 1:
        if np.any(p <= 0):
            raise ValueError("adaptation gain P (diagonal) must be > 0 everywhere")
        shape_ok = n_features is None or p.shape == (n_features,)
    elif p.ndim == 2:
        if p.shape[0] != p.shape[1] or not np.allclose(
            p, p.T, atol=1e-8 * max(1.0, np.abs(p).max())
        ):
            raise ValueError(f"adaptation gain P must be a symmetric matrix, got shape {p.shape}")
        if np.linalg.eigvalsh(p).min() <= 0:
            raise ValueError(
                "adaptation gain P must be positive definite (smallest eigenvalue <= 0)"
            )
        shape_ok = n_features is None or p.shape == (n_features, n_features)
    else:
        raise ValueError(
            f"adaptation gain P must be a scalar, a vector or a matrix, got ndim {p.ndim}"
        )
    if not shape_ok:
        raise ValueError(f"adaptation gain P has shape {p.shape}, the network has N = {n_features}")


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


def gradient_law(P) -> AdaptationLaw:
    """The paper's law, ``â̇ = −P Yᵀ s`` (eq. 7).

    Args:
      P: adaptation gain: a scalar > 0, a positive ``(N,)`` diagonal, or a symmetric
        positive-definite ``(N, N)`` matrix. The paper's Baxter value is 0.05.

    Returns:
      An :class:`AdaptationLaw` that ignores the incoming ``a_dot`` (it is the
      first link of a chain) and returns ``−P Yᵀ s``.
    """
    check_gain_matrix(P)

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        del a_dot, a_hat, dt
        return -apply_gain(P, signals.Y.T @ signals.s), state

    return AdaptationLaw(init, update)


def sigma_modification(sigma) -> AdaptationLaw:
    """σ-modification: ``â̇ ← â̇ − σ (â − a0)``, a leak toward the initial estimate
    that bounds ``â`` under persistent disturbances (Ioannou & Kokotovic).

    Args:
      sigma: leak rate, 1/s, >= 0.
    """
    s = _concrete(sigma)
    if s is not None and (not np.all(np.isfinite(s)) or np.any(s < 0)):
        raise ValueError(f"sigma must be finite and >= 0, got {s}")

    def init(a0):
        return AnchorState(a0=jnp.asarray(a0))

    def update(a_dot, state, a_hat, signals, dt):
        return a_dot - sigma * (a_hat - state.a0), state

    return AdaptationLaw(init, update)


def dead_zone(width) -> AdaptationLaw:
    """Dead zone: no adaptation while ``‖s‖₂ <= width``, so noise and small
    modelling errors cannot make ``â`` drift.

    Args:
      width: rad/s, >= 0.
    """
    w = _concrete(width)
    if w is not None and (not np.isfinite(w) or w < 0):
        raise ValueError(f"dead-zone width must be finite and >= 0, got {w}")

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        return jnp.where(safe_norm(signals.s) <= width, jnp.zeros_like(a_dot), a_dot), state

    return AdaptationLaw(init, update)


def projection(radius) -> AdaptationLaw:
    """Parameter projection onto the ball ``‖â − a0‖₂ <= radius``.

    The Euler step ``â + Δt â̇`` is projected onto the ball and ``â̇`` replaced by
    the step that reaches the projected point, so ``â`` never leaves the ball.

    Args:
      radius: > 0, in the units of ``a``.
    """
    r = _concrete(radius)
    if r is not None and (not np.isfinite(r) or r <= 0):
        raise ValueError(f"projection radius must be finite and > 0, got {r}")

    def init(a0):
        return AnchorState(a0=jnp.asarray(a0))

    def update(a_dot, state, a_hat, signals, dt):
        target = a_hat + dt * a_dot - state.a0
        norm = safe_norm(target)
        scale = jnp.where(norm > radius, radius / jnp.maximum(norm, 1e-30), 1.0)
        return (state.a0 + scale * target - a_hat) / dt, state

    return AdaptationLaw(init, update)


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
    g = _concrete(gamma)
    if g is not None and (not np.isfinite(g) or g < 0):
        raise ValueError(f"normalisation gamma must be finite and >= 0, got {g}")

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        return a_dot / (1.0 + gamma * jnp.sum(jnp.square(signals.Y))), state

    return AdaptationLaw(init, update)


def prediction_error(signals, a_hat):
    """``ε = W â − y``: the regressor at the measured motion predicting the command that
    produced it (``signals.W``, ``signals.y``; :func:`~nacjax.controllers.neural_adaptive`
    computes them for a law that asks)."""
    return signals.W @ a_hat - signals.y


def composite(P, weight) -> AdaptationLaw:
    """Composite adaptation (Slotine & Li 1989): ``â̇ ← â̇ − κ P Wᵀ ε``, the tracking
    error's gradient plus the prediction error's (:func:`prediction_error`), so that
    ``â`` also learns from how well it predicts the command the plant needed.

    Args:
      P: the adaptation gain of :func:`gradient_law`.
      weight: ``κ`` (>= 0; 0: the law unchanged), 1/rad² in the command's units.
    """
    w = _concrete(weight)
    if w is not None and (not np.isfinite(w) or w < 0):
        raise ValueError(f"composite weight must be finite and >= 0, got {w}")

    def init(a0):
        return EmptyState()

    def update(a_dot, state, a_hat, signals, dt):
        eps = prediction_error(signals, a_hat)
        return a_dot - weight * apply_gain(P, signals.W.T @ eps), state

    return AdaptationLaw(init, update)


class CovarianceState(NamedTuple):
    """The covariance law's gain as its change from ``P(0)`` (``P = P0 + dP``, so that
    ``P(0)`` is the traced gain of each step, not a value fixed when the state was
    made) and the anchor ``a0``."""

    dP: jnp.ndarray
    a0: jnp.ndarray


def _as_matrix(P, n):
    P = jnp.asarray(P, jnp.float32)
    if P.ndim == 2:
        return P
    return jnp.eye(n, dtype=jnp.float32) * P


def covariance_law(P0, R, Q, forget) -> AdaptationLaw:
    """Neural-Fly's composite law on a fixed basis (O'Connell et al. 2022, eq. 7-8, in
    this library's sign of ``s``), a Kalman-Bucy filter of ``â`` from the prediction
    error with the tracking term beside it::

        â̇ = −λ (â − a0) − P Wᵀ R⁻¹ (W â − y) − P Yᵀ s
        Ṗ = −2λ P + Q − P Wᵀ R⁻¹ W P

    (``λ``: ``forget``, the pull toward the initial estimate, toward zero there;
    Euler steps at the control rate, ``P`` kept symmetric). With ``λ = Q = 0`` and no
    tracking term it is continuous-time recursive least squares.

    Args:
      P0: ``P(0)``: a scalar, diagonal or matrix, positive definite.
      R: the prediction error's weight (rad², > 0).
      Q: the process noise (a scalar times the identity, >= 0).
      forget: ``λ`` (1/s, >= 0).
    """
    check_gain_matrix(P0)
    for name, v, lo in (("R", R, "> 0"), ("Q", Q, ">= 0"), ("forget", forget, ">= 0")):
        c = _concrete(v)
        if c is not None and (not np.isfinite(c) or (c <= 0 if lo == "> 0" else c < 0)):
            raise ValueError(f"covariance law needs {name} {lo}, got {c}")

    def init(a0):
        a0 = jnp.asarray(a0)
        n = a0.shape[0]
        return CovarianceState(dP=jnp.zeros((n, n), jnp.float32), a0=a0)

    def update(a_dot, state, a_hat, signals, dt):
        del a_dot
        n = a_hat.shape[0]
        P, W = _as_matrix(P0, n) + state.dP, signals.W
        eps = prediction_error(signals, a_hat)
        a_dot = -forget * (a_hat - state.a0) - P @ (W.T @ eps / R + signals.Y.T @ signals.s)
        PW = P @ W.T
        P_dot = -2.0 * forget * P + Q * jnp.eye(n, dtype=P.dtype) - PW @ PW.T / R
        dP = state.dP + dt * P_dot
        return a_dot, CovarianceState(dP=0.5 * (dP + dP.T), a0=state.a0)

    return AdaptationLaw(init, update)


def covariance(state: CovarianceState, P0) -> jnp.ndarray:
    """The covariance law's ``P`` in its ``state``, with ``P(0) = P0``."""
    return _as_matrix(P0, state.dP.shape[0]) + state.dP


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
