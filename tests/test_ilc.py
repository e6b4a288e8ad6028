"""Iterative learning control against its known convergence on a linear plant: the
trial-to-trial error of P-type ILC is ``(I − L G S)ᵏ e₀`` with ``G`` the plant's lifted
(Toeplitz) matrix, time reversal gives ``Gᵀ e`` exactly, gradient ILC's error falls
monotonically, and the Q-filter has no phase lag."""

import jax.numpy as jnp
import numpy as np
import pytest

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


def _lowpass_by_loop(x, cutoff_hz, dt):
    """The Q-filter as it was first written, one sample at a time: ``acc += a (x −
    acc)`` from ``acc = x[0]``, forward, then backward over the result."""
    x = np.asarray(x, np.float64)
    a = -np.expm1(-2.0 * np.pi * cutoff_hz * dt)

    def once(z):
        out = np.empty_like(z)
        acc = z[0]
        for k in range(z.shape[0]):
            acc = acc + a * (z[k] - acc)
            out[k] = acc
        return out

    return once(once(x)[::-1])[::-1]


def test_q_filter_equals_the_per_sample_loop_to_rounding():
    """scipy's ``lfilter`` forward and backward, each from rest at its first sample, is
    the per-sample recursion: equal to float64 rounding (a few units in the last place
    of the largest value; measured 3.5 ulp at most on these arrays), for one rollout
    ``(T, n)`` and a batch ``(T, B, n)``."""
    rng = np.random.default_rng(0)
    for shape, hz, dt in (
        ((2000, 7), 2.0, 0.01),
        ((1000, 20, 7), 2.0, 0.01),
        ((300, 3), 40.0, 1e-3),
    ):
        x = 3.0 * rng.normal(size=shape) + 1.0
        want = _lowpass_by_loop(x, hz, dt)
        got = ilc.zero_phase_lowpass(x, hz, dt)
        assert got.shape == x.shape
        ulp = np.spacing(np.abs(want).max())
        assert np.abs(got - want).max() <= 8 * ulp
    assert np.array_equal(ilc.zero_phase_lowpass(x, np.inf, dt), x)  # no Q-filter


def test_trial_runner_follows_the_lifted_closed_form_per_rollout():
    """:func:`ilc.run_trials` over a batch of two rollouts, each its own gain: trial
    ``k``'s error is ``(I − L G S)ᵏ e₀`` for each, the norms it reports are theirs, and
    ``diverged`` flags the trials its rule says."""
    a, b = 0.3, 0.5
    r, G = _target(), _lifted(a, b)
    gains = [0.5, 1.0]

    def rollout(U):  # (B, T, 1) -> the errors, every rollout the same plant and target
        return np.stack([_plant(u[:, 0], a, b)[:, None] - r for u in U])

    settings = ilc.TrialSettings(trials=6, lead=1, q_hz=np.inf)
    seen = []
    result = ilc.run_trials(
        rollout,
        "p-type",
        gains,
        (2, T, 1),
        DT,
        settings,
        diverged=lambda e: np.abs(e).max() > 0.5,
        on_trial=lambda k, errors: seen.append(k),
    )
    S = np.eye(T, k=1)
    S[-1, -1] = 1.0
    e0 = rollout(np.zeros((1, T, 1)))[0]
    for i, L in enumerate(gains):
        for k in range(settings.trials):
            want = np.linalg.matrix_power(np.eye(T) - L * G @ S, k) @ e0
            assert result.errors[k, i] == pytest.approx(np.linalg.norm(want), rel=1e-10)
            assert result.diverged[k, i] == (np.abs(want).max() > 0.5)
    assert seen == list(range(settings.trials))
    assert result.diverged[0].all() and not result.diverged[-1].any()
