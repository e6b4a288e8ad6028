"""Iterative learning control against its known convergence on a linear plant: the
trial-to-trial error of P-type ILC is ``(I − L G S)ᵏ e₀`` with ``G`` the plant's lifted
(Toeplitz) matrix, time reversal gives ``Gᵀ e`` exactly, gradient ILC's error falls
monotonically, and the Q-filter has no phase lag."""

import jax.numpy as jnp
import numpy as np

from nacjax import ilc, references

T, DT = 200, 0.01


def _plant(u, a=0.9, b=0.3):
    """``y[k] = a y[k−1] + b u[k−1]`` from rest: a first-order lag with one tick of
    delay, simulated step by step."""
    u = np.asarray(u, np.float64)
    y = np.zeros_like(u)
    for k in range(1, len(u)):
        y[k] = a * y[k - 1] + b * u[k - 1]
    return y


def _lifted(a=0.9, b=0.3):
    h = np.zeros(T)
    h[1:] = b * a ** np.arange(T - 1)
    return np.array([[h[i - j] if i >= j else 0.0 for j in range(T)] for i in range(T)])


def _target():
    t = np.arange(T) * DT
    return (np.sin(2 * np.pi * 0.8 * t) * (1 - np.cos(2 * np.pi * t / t[-1])))[:, None]


def test_p_type_follows_its_lifted_closed_form():
    """``e_{k+1} = (I − L G S) e_k``; with ``‖I − L G S‖_∞ = |1 − L b| + L b a / (1 − a)
    = 0.71 < 1`` the error's largest value falls every trial (Bristow et al. 2006)."""
    a, b, L = 0.3, 0.5, 1.0
    r, G = _target(), _lifted(a, b)
    u = np.zeros((T, 1))
    e0 = _plant(u[:, 0], a, b)[:, None] - r
    e = e0
    norms = [np.abs(e0).max()]
    for _ in range(10):
        u = ilc.p_type_update(u, e, L, lead=1, cutoff_hz=np.inf, dt=DT)
        e = _plant(u[:, 0], a, b)[:, None] - r
        norms.append(np.abs(e).max())
    S = np.eye(T, k=1)  # e(· + 1), the last value held
    S[-1, -1] = 1.0
    want = np.linalg.matrix_power(np.eye(T) - L * G @ S, 10) @ e0
    assert np.allclose(e, want, atol=1e-12)
    assert all(y < x for x, y in zip(norms, norms[1:], strict=False))
    assert norms[-1] < 0.05 * norms[0]


def test_time_reversal_gives_the_transpose_and_gradient_ilc_descends():
    r, G = _target(), _lifted()
    u = np.zeros((T, 1))
    norms = []
    for _ in range(15):
        y = _plant(u[:, 0])[:, None]
        e = y - r
        norms.append(np.linalg.norm(e))
        probe = ilc.reversed_probe(u, e, eps=1e-3)
        y_probe = _plant(probe[:, 0])[:, None]
        gte = (y_probe - y)[::-1] / 1e-3
        assert np.allclose(gte, G.T @ e, atol=1e-8)
        step = 1.0 / np.linalg.norm(G, 2) ** 2
        u = ilc.gradient_step(u, y, y_probe, 1e-3, step)
    assert all(b <= a + 1e-12 for a, b in zip(norms, norms[1:], strict=False))
    assert norms[-1] < 0.5 * norms[0]


def test_q_filter_is_zero_phase():
    t = np.arange(2000) * 1e-3
    x = np.sin(2 * np.pi * 2.0 * t)[:, None]
    y = ilc.zero_phase_lowpass(x, 4.0, 1e-3)
    mid = slice(500, 1500)
    gain = np.abs(y[mid]).max() / np.abs(x[mid]).max()
    assert abs(gain - 1 / (1 + (2.0 / 4.0) ** 2)) < 0.02
    assert abs(np.argmax(y[mid, 0]) - np.argmax(x[mid, 0])) <= 1  # no lag


def test_learned_reference_carries_the_command():
    base = references.sinusoids([0.5], [0.25])
    u = jnp.arange(10.0)[:, None]
    ref = ilc.Learned(base, u, 0.01)(0.031)
    assert float(ref.feedforward[0]) == 3.0
    assert np.allclose(ref.q, base(0.031).q)
