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


def test_covariance_gain_follows_its_riccati_equation_with_forgetting_and_noise():
    """One tick of the gain: ``P ← P + Δt (−2λ P + Q I − P Wᵀ R⁻¹ W P)`` (O'Connell et
    al. 2022, eq. 8), each term by hand; and with nothing measured, ``P`` settles where
    the forgetting and the noise balance, ``Q / 2λ``."""
    rng = np.random.default_rng(3)
    N, dt, R, Q, lam = 4, 0.01, 0.5, 0.3, 0.7
    P0 = np.diag(rng.uniform(0.5, 2.0, N))
    W = rng.normal(size=(2, N)).astype(np.float32)
    law = adaptation.covariance_law(jnp.asarray(P0, jnp.float32), R, Q, lam)
    st = law.init(jnp.zeros(N))
    _, st = law.update(jnp.zeros(N), st, jnp.zeros(N), _signals(W, jnp.zeros(2)), dt)
    W64 = W.astype(np.float64)
    P_dot = -2 * lam * P0 + Q * np.eye(N) - P0 @ W64.T @ W64 @ P0 / R
    got = np.asarray(adaptation.covariance.covariance(st, jnp.asarray(P0, jnp.float32)))
    np.testing.assert_allclose(got, P0 + dt * P_dot, rtol=1e-5, atol=1e-6)
    zero = jnp.zeros((2, N))

    def tick(st, _):
        _, st = law.update(jnp.zeros(N), st, jnp.zeros(N), _signals(zero, jnp.zeros(2)), dt)
        return st, None

    st, _ = jax.lax.scan(tick, law.init(jnp.zeros(N)), None, length=3000)
    settled = np.asarray(adaptation.covariance.covariance(st, jnp.asarray(P0, jnp.float32)))
    np.testing.assert_allclose(settled, Q / (2 * lam) * np.eye(N), atol=1e-4)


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


class _TorqueLaw:
    """A network whose law has its own units, as Slotine-Li's: the law's regressor
    ``Y_r`` (``law_regressor``) and the command's ``K⁻¹ Y_r`` (``regressor``)."""

    def __init__(self, seed, K):
        self.A = jnp.asarray(np.random.default_rng(seed).normal(size=(3, len(K), 4)), jnp.float32)
        self.law_units = jnp.asarray(K, jnp.float32)
        self.n_features = 4

    def law_regressor(self, params, qd1, q, qd2, qdd):
        A = self.A
        return A[0] * qdd[:, None] + A[1] * qd1[:, None] + A[2] * jnp.sin(q)[:, None]

    def regressor(self, params, qd1, q, qd2, qdd):
        return self.law_regressor(params, qd1, q, qd2, qdd) / self.law_units[:, None]


def test_a_torque_unit_law_takes_y_r_and_the_command_k_inverse_y_r():
    """One jitted step of the controller with a network whose law is in the torque's
    units (Slotine-Li's): the command is ``K⁻¹ Y_r â − K_s s − k sat(s/φ)`` and the law
    ``â̇ = −P Y_rᵀ s`` (Slotine & Li 1987), not ``−P Y_rᵀ K⁻¹ s``; both by hand in numpy."""
    K = np.asarray([843.0, 250.0, 400.0])
    net = _TorqueLaw(0, K)
    n, dt, P = 3, 0.01, 0.3
    lam, ks, k, phi = np.asarray([3.0, 6.0, 10.0]), np.asarray([0.1, 0.01, 0.05]), 0.2, 0.5
    ctrl = controllers.neural_adaptive(net, switching="saturation", dt=dt)
    gains = controllers.Gains(
        pd=controllers.pd_gains(n),
        adaptive=controllers.adaptive_gains(n, lam=lam, ks=ks, k=k, phi=phi),
        adaptation=adaptation.adaptation_gains(P=P),
    )
    rng = np.random.default_rng(1)
    q, qd, rq, rqd, rqdd = (rng.normal(size=n) for _ in range(5))
    a0 = rng.normal(size=4)
    f = jnp.float32
    state = ctrl.init(jnp.asarray(a0, f), jnp.asarray(q, f))
    ref = controllers.Reference(
        q=jnp.asarray(rq, f), qd=jnp.asarray(rqd, f), qdd=jnp.asarray(rqdd, f)
    )
    step = jax.jit(lambda q, qd: ctrl.step(gains, {}, state, q, qd, ref)[:2])
    cmd, new = step(jnp.asarray(q, f), jnp.asarray(qd, f))
    e, edot = q - rq, qd - rqd
    s, qd_r, qdd_r = edot + lam * e, rqd - lam * e, rqdd - lam * edot
    A = np.asarray(net.A, np.float64)
    Y_r = A[0] * qdd_r[:, None] + A[1] * qd_r[:, None] + A[2] * np.sin(q)[:, None]
    want_cmd = (Y_r / K[:, None]) @ a0 - ks * s - k * np.clip(s / phi, -1, 1)
    np.testing.assert_allclose(np.asarray(cmd), want_cmd, rtol=1e-5, atol=1e-6)
    want_a = a0 - dt * P * Y_r.T @ s
    np.testing.assert_allclose(np.asarray(new.a_hat), want_a, rtol=1e-5, atol=1e-6)
    # the command's K⁻¹ in the law would be another step, far outside the tolerance
    k_weighted = a0 - dt * P * (Y_r / K[:, None]).T @ s
    assert np.abs(k_weighted - want_a).max() > 1e3 * np.abs(np.asarray(new.a_hat) - want_a).max()


def test_a_torque_unit_law_predicts_in_torque():
    """A predicting law gets ``W = Y_r`` at the measured motion and ``y = K (θ_m − known)``:
    ``K`` times what the same network in the command's units predicts."""
    K = np.asarray([843.0, 250.0, 400.0])
    torque = _TorqueLaw(2, K)

    class _Command:  # the same regressor, the law in the command's units
        regressor = torque.regressor

    rng = np.random.default_rng(3)
    q, qd, qd2, applied = (jnp.asarray(rng.normal(size=3), jnp.float32) for _ in range(4))
    mem = prediction_memory(jnp.asarray(rng.normal(size=3), jnp.float32))
    mem = mem._replace(qd1=qd2, qd2=qd)
    W_t, y_t, _ = predict(torque, {}, mem, q, qd, applied, 10.0, 0.01)
    W_c, y_c, _ = predict(_Command(), {}, mem, q, qd, applied, 10.0, 0.01)
    np.testing.assert_allclose(np.asarray(W_t), K[:, None] * np.asarray(W_c), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(y_t), K * np.asarray(y_c), rtol=1e-5)
    assert np.abs(np.asarray(y_c)).min() > 1e-3  # a command to predict
