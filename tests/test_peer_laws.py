"""The peers' adaptation laws against their defining equations on linear problems:
Neural-Fly's covariance law is recursive least squares (its batch solution in closed
form), the composite law's prediction term descends to the least-squares fit, and a
predicting controller gets the measured acceleration and the applied command."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nacjax import adaptation, controllers
from nacjax.controllers.adaptive import predict, prediction_memory


def _signals(W, y, Y=None, s=None):
    n, N = W.shape
    z = jnp.zeros(n)
    return controllers.Signals(
        e=z,
        edot=z,
        s=z if s is None else s,
        qd_r=z,
        qdd_r=z,
        Y=jnp.zeros((n, N)) if Y is None else Y,
        command=z,
        W=W,
        y=y,
    )


def _problem(seed, T=4000, n=3, N=5, noise=0.05):
    rng = np.random.default_rng(seed)
    a_true = rng.normal(size=N)
    W = rng.normal(size=(T, n, N))
    y = np.einsum("tij,j->ti", W, a_true) + noise * rng.normal(size=(T, n))
    return a_true, W.astype(np.float32), y.astype(np.float32)


def _run(law, a0, W, y, dt):
    state = law.init(jnp.asarray(a0, jnp.float32))

    def body(carry, wy):
        a, st = carry
        a, st, _ = adaptation.adapt(law, st, a, _signals(*wy), dt)
        return (a, st), None

    (a, st), _ = jax.lax.scan(body, (jnp.asarray(a0, jnp.float32), state), (W, y))
    return np.asarray(a), st


def test_covariance_law_is_recursive_least_squares():
    """With λ = Q = 0 and no tracking term, ``â(T)`` is the regularised least-squares
    fit ``argmin Σ dt |W â − y|² / R + (â − a0)ᵀ P0⁻¹ (â − a0)`` and ``P(T)⁻¹`` its
    information matrix (Euler at dt: to O(dt))."""
    a_true, W, y = _problem(0)
    N, dt, R, p0 = W.shape[2], 1e-3, 0.1, 2.0
    a0 = np.zeros(N)
    law = adaptation.covariance_law(p0, R, 0.0, 0.0)
    a, state = _run(law, a0, W, y, dt)
    info = np.eye(N) / p0 + dt * np.einsum("tij,tik->jk", W, W) / R
    ls = np.linalg.solve(info, a0 / p0 + dt * np.einsum("tij,ti->j", W, y) / R)
    assert np.abs(a - ls).max() < 0.02 * np.abs(ls).max()
    assert np.abs(ls - a_true).max() > 3 * np.abs(a - ls).max()  # the noise moves the fit
    P_inv = np.linalg.inv(np.asarray(adaptation.covariance.covariance(state, p0), np.float64))
    assert np.abs(P_inv - info).max() < 0.02 * np.abs(info).max()


def test_covariance_law_forgets_and_tracks():
    """The forgetting pulls toward ``a0`` where nothing is measured; the tracking term
    is ``−P Yᵀ s``."""
    N = 4
    law = adaptation.covariance_law(1.0, 1.0, 0.0, 0.5)
    a0 = jnp.ones(N)
    st = law.init(a0)
    zero = jnp.zeros((2, N))
    a_dot, _ = law.update(jnp.zeros(N), st, 3.0 * a0, _signals(zero, jnp.zeros(2)), 0.01)
    assert np.allclose(a_dot, -0.5 * 2.0 * np.ones(N))
    Y = jnp.asarray(np.random.default_rng(1).normal(size=(2, N)), jnp.float32)
    s = jnp.asarray([0.3, -0.2])
    a_dot, _ = law.update(jnp.zeros(N), st, a0, _signals(zero, jnp.zeros(2), Y, s), 0.01)
    assert np.allclose(a_dot, -(Y.T @ s), atol=1e-6)
    with pytest.raises(ValueError, match="R must be finite and > 0"):
        adaptation.covariance_law(1.0, 0.0, 0.0, 0.0)


def test_composite_term_descends_to_the_least_squares_fit():
    """``â̇ = −κ P Wᵀ (W â − y)`` on a fixed ``W`` converges to ``lstsq(W, y)``."""
    rng = np.random.default_rng(2)
    W = rng.normal(size=(8, 3)).astype(np.float32)
    y = rng.normal(size=8).astype(np.float32)
    law = adaptation.chain(adaptation.gradient_law(0.5), adaptation.composite(0.5, 2.0))
    T = 3000
    a, _ = _run(law, np.zeros(3), np.broadcast_to(W, (T, 8, 3)), np.broadcast_to(y, (T, 8)), 1e-2)
    assert np.allclose(a, np.linalg.lstsq(W, y, rcond=None)[0], atol=1e-4)


def test_config_builds_the_peer_laws():
    cfg = adaptation.AdaptationConfig(("composite", "normalised"))
    assert cfg.predicts and not adaptation.AdaptationConfig().predicts
    assert adaptation.AdaptationConfig(base="covariance").predicts
    with pytest.raises(ValueError, match="base must be one of"):
        adaptation.AdaptationConfig(base="kalman")
    with pytest.raises(ValueError, match="drop 'composite'"):
        adaptation.AdaptationConfig(("composite",), base="covariance")


class _Linear:
    """``θ_m = [θ̈, θ̇, θ] a`` per joint (one joint): a regressor whose ``W`` is known."""

    n_features = 3

    def regressor(self, params, qd1, q, qd2, qdd):
        return jnp.stack([qdd, qd1, q], axis=-1)


def test_prediction_takes_the_measured_acceleration_and_the_applied_command():
    """On a motion ``θ = sin t`` sampled at dt, ``W`` holds the filtered central
    difference of ``θ̇`` of the tick before (``θ̈``, lagging by the filter) and that
    tick's position and velocity filtered alike; ``y`` the applied command filtered."""
    dt, fc = 1e-3, 20.0
    t = np.arange(0, 2.0, dt)
    mem = prediction_memory(jnp.zeros(1))
    for tk in t:
        q, qd = jnp.asarray([np.sin(tk)]), jnp.asarray([np.cos(tk)])
        W, y, mem = predict(_Linear(), {}, mem, q, qd, jnp.asarray([2.0]), fc, dt)
    when = t[-1] - dt - 1.0 / (2 * np.pi * fc)  # the tick before, less the filter's lag
    assert abs(float(W[0, 0]) + np.sin(when)) < 3e-3
    assert abs(float(W[0, 1]) - np.cos(when)) < 3e-3
    assert abs(float(W[0, 2]) - np.sin(when)) < 3e-3
    assert abs(float(y[0]) - 2.0) < 1e-6
