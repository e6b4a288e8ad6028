"""The paper's stability claim, checked numerically on the pendulum.

With the true regressor of the rigid pendulum (``nacjax.networks.true_regressor``)
in place of the network, ``V = ½ I s² + ½ k_p ãᵀ P⁻¹ ã`` must not increase along
the closed loop, and the tracking error must go to zero. The controller runs at
100 Hz with a zero-order hold while the plant integrates at 2 kHz, so ``V`` can
rise by a discretisation error within a tick: measured at most 4.0e-4 of ``V(0)`` (``studies/integration_accuracy/accuracy.py``)
per tick; the test allows 2e-3 of ``V(0)`` and requires a net decrease.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import nacjax
from nacjax import controllers, loops, networks, references
from nacjax.adaptation import adaptation_gains

PER_TICK_TOL = 2e-3  # of V(0)


@pytest.fixture(scope="module")
def lyapunov_run(pendulum):
    net, params = networks.pendulum_true_regressor(0.5**2 / 12 + 0.25**2, 1.0, 0.25, 50.0)
    ctrl = controllers.make_controller(net, switching="saturation", dt=pendulum.control_dt)
    gains = controllers.Gains(
        pd=controllers.pd_gains(1),
        adaptive=controllers.adaptive_gains(1, lam=5.0, ks=0.05, k=0.0),
        adaptation=adaptation_gains(P=0.2),
    )
    wrong = params.replace(a=params.a * jnp.array([1.5, 0.5, 1.0, 0.0]))  # a wrong â(0)
    inputs = loops.make_inputs(
        pendulum,
        references.sinusoids([0.5], [0.3]),
        gains,
        net=wrong,
        q0=jnp.zeros(1),
        a_true=params.a,
    )
    run = nacjax.jit(
        loops.make_rollout(pendulum, ctrl, loops.LoopConfig(n_ticks=3000, lyapunov=True))
    )
    return run, inputs


def test_lyapunov_function_does_not_increase(lyapunov_run):
    run, inputs = lyapunov_run
    _, log = run(inputs)
    V = np.asarray(log.V)
    assert np.all(np.isfinite(V))
    assert np.max(np.diff(V)) <= PER_TICK_TOL * V[0]
    assert V[-1] < 0.7 * V[0]


def test_tracking_error_goes_to_zero_with_adaptation(lyapunov_run):
    run, inputs = lyapunov_run
    _, log = run(inputs)
    e = np.abs(np.asarray(log.e)[:, 0])
    assert e[-500:].max() < 2e-3  # last 5 s
    assert e[-500:].max() < 0.1 * e[:300].max()


def test_without_adaptation_a_wrong_estimate_keeps_an_error(lyapunov_run):
    run, inputs = lyapunov_run
    _, log = run(inputs.replace(adapt_on_time=jnp.float32(1e9)))
    e = np.abs(np.asarray(log.e)[:, 0])
    assert e[-500:].max() > 2e-2
    assert float(np.asarray(log.a_norm)[0]) == pytest.approx(float(np.asarray(log.a_norm)[-1]))


def test_logged_lyapunov_value_recomputed_in_numpy(lyapunov_run, pendulum):
    """V from the log's own signals, recomputed without nacjax's control code: ``â``
    integrated tick by tick with ``â ← â − Δt P Yᵀ s`` from the true regressor at the
    logged state, ``M`` from MuJoCo C, ``V = ½ M s² + ½ k_p ãᵀ P⁻¹ ã``."""
    import mujoco

    run, inputs = lyapunov_run
    _, log = run(inputs)
    m = mujoco.MjModel.from_xml_path(pendulum.path)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((1, 1))
    mujoco.mj_fullM(m, d, M)
    kp, P, lam, dt = 50.0, 0.2, 5.0, pendulum.control_dt
    t = np.asarray(log.t, np.float64)
    q, qd = np.asarray(log.q, np.float64)[:, 0], np.asarray(log.qd, np.float64)[:, 0]
    w = 2 * np.pi * 0.3
    ref_q, ref_qd, ref_qdd = (
        0.5 * np.sin(w * t),
        0.5 * w * np.cos(w * t),
        -0.5 * w * w * np.sin(w * t),
    )
    e, edot = q - ref_q, qd - ref_qd
    s = edot + lam * e
    # float32 reference at t up to 30 s: ~1e-5 rad/s of rounding in s
    np.testing.assert_allclose(np.asarray(log.s)[:, 0], s, rtol=1e-4, atol=5e-5)
    Y = np.stack([ref_qdd - lam * edot, np.sin(q), q, ref_qd - lam * e], axis=1)
    a_true = np.asarray(inputs.a_true, np.float64)
    a = np.asarray(inputs.net.a, np.float64).copy()
    V = np.empty(len(t))
    for k in range(len(t)):
        at = a - a_true
        V[k] = 0.5 * M[0, 0] * s[k] ** 2 + 0.5 * kp * at @ at / P
        a = a - dt * P * Y[k] * s[k]
    np.testing.assert_allclose(np.asarray(log.V), V, rtol=2e-3, atol=1e-4 * V[0])
    assert np.max(np.diff(V)) <= PER_TICK_TOL * V[0]
