"""The controllers, the adaptation laws and the slow update against formulas written
out in NumPy, each in a state where the term under test acts.

Nothing on the reference side calls nacjax's control code: the regressor is a
known function (evaluated again in NumPy), the laws are the textbook formulas,
the network for the slow update is the independent NumPy network of the CPU
baseline (``nacjax.bench.baselines.numpy_regressor``, a separate implementation
of the same architecture).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nacjax import adaptation, controllers, loops, networks
from nacjax.adaptation import AdaptationConfig, adaptation_gains, build_law
from nacjax.bench.baselines import numpy_regressor
from nacjax.controllers import Reference, Signals

N_JOINTS = 3


class _KnownRegressor:
    """``Y_i = [θ̈_r,i, sin θ_i, θ_i, θ̇_r,i, θ̇_i]``: a fixed, nonlinear regressor."""

    n_features = 5

    def regressor(self, params, qd1, q, qd2, qdd):
        del params
        return jnp.stack([qdd, jnp.sin(q), q, qd1, qd2], axis=-1)


def _known_regressor_np(qd1, q, qd2, qdd):
    return np.stack([qdd, np.sin(q), q, qd1, qd2], axis=-1)


A_HAT = np.array([0.4, -0.3, 1.1, 0.2, -0.5], np.float32)
LAM = np.array([3.0, 6.0, 20.0], np.float32)
KS = np.array([0.1, 0.01, 0.05], np.float32)
K = np.array([0.02, 0.05, 0.1], np.float32)
PHI = np.array([0.05, 0.1, 2.0], np.float32)
Q = np.array([0.3, -0.4, 0.1], np.float32)
QD = np.array([0.5, 0.2, -0.7], np.float32)
REF_Q = np.array([0.25, -0.35, 0.12], np.float32)
REF_QD = np.array([0.4, 0.1, -0.5], np.float32)
REF_QDD = np.array([-1.0, 0.3, 2.0], np.float32)


def _gains(switch_gain=K, k1=0.2, k2=0.1, **law):
    n = N_JOINTS
    return controllers.Gains(
        pd=controllers.pd_gains(n, k1, k2),
        adaptive=controllers.adaptive_gains(n, lam=LAM, ks=KS, k=switch_gain, phi=PHI),
        adaptation=adaptation_gains(**{"P": 0.5, **law}),
    )


def _eq6_np(switching):
    e, edot = Q - REF_Q, QD - REF_QD
    s = edot + LAM * e
    qd_r, qdd_r = REF_QD - LAM * e, REF_QDD - LAM * edot
    Y = _known_regressor_np(qd_r, Q, QD, qdd_r)
    sw = np.sign(s) if switching == "sign" else np.clip(s / PHI, -1.0, 1.0)
    return Y @ A_HAT - KS * s - K * sw, s, Y


def _step(ctrl, gains, state=None, adapt=True):
    state = ctrl.init(A_HAT, np.zeros(N_JOINTS)) if state is None else state
    ref = Reference(q=jnp.asarray(REF_Q), qd=jnp.asarray(REF_QD), qdd=jnp.asarray(REF_QDD))
    return ctrl.step(gains, None, state, jnp.asarray(Q), jnp.asarray(QD), ref, adapt)


@pytest.mark.parametrize("switching", ["sign", "saturation"])
def test_adaptive_command_is_eq6(switching):
    """``θ_m = Y â − K_s s − k sgn(s)`` (or ``k sat(s/φ)``), k > 0, no limits; the
    boundary layers are chosen so that one joint is inside its layer and one is
    outside on each side (s/φ = 5, −2, −0.3)."""
    ctrl = controllers.make_controller(
        _KnownRegressor(), switching=switching, limits=controllers.no_limits(N_JOINTS)
    )
    expected, s, _ = _eq6_np(switching)
    assert np.any(np.abs(s) < PHI) and np.any(s > PHI) and np.any(s < -PHI)
    theta_m, _, info = _step(ctrl, _gains())
    np.testing.assert_allclose(np.asarray(info.signals.s), s, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(theta_m), expected, rtol=1e-5, atol=1e-6)
    # the switching term is there: k = 0 moves the command by exactly k sgn/sat
    theta_0, _, _ = _step(ctrl, _gains(switch_gain=0.0))
    sw = np.sign(s) if switching == "sign" else np.clip(s / PHI, -1, 1)
    np.testing.assert_allclose(np.asarray(theta_0) - np.asarray(theta_m), K * sw, rtol=1e-4)


def test_pd_command_with_velocity_gain():
    """``θ_m = θ_d − K₁ e − K₂ ė`` with per-joint K₁, K₂ > 0."""
    k1, k2 = np.array([0.2, 0.5, 0.1], np.float32), np.array([0.1, 0.3, 0.05], np.float32)
    ctrl = controllers.make_controller(None, kind="pd", limits=controllers.no_limits(N_JOINTS))
    theta_m, new, info = _step(ctrl, _gains(k1=k1, k2=k2))
    expected = REF_Q - k1 * (Q - REF_Q) - k2 * (QD - REF_QD)
    np.testing.assert_allclose(np.asarray(theta_m), expected, rtol=1e-6)
    assert int(info.fault) == 0
    np.testing.assert_array_equal(np.asarray(new.a_hat), A_HAT)
    # PD's signals: e, ė and s = ė + e (Λ = I); no regressor (Y has no columns)
    sig = info.signals
    np.testing.assert_allclose(np.asarray(sig.e), Q - REF_Q, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(sig.edot), QD - REF_QD, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(sig.s), (QD - REF_QD) + (Q - REF_Q), rtol=1e-6)
    assert sig.Y.shape == (N_JOINTS, 0)


def test_controller_step_adapts_a_hat_by_the_papers_law_with_sigma():
    """Through the controller API, with â ≠ a0: ``â + Δt (−P Yᵀ s − σ (â − a0))``."""
    ctrl = controllers.make_controller(
        _KnownRegressor(),
        switching="sign",
        adaptation=AdaptationConfig(("sigma",)),
        limits=controllers.no_limits(N_JOINTS),
        dt=0.01,
    )
    a0 = A_HAT - np.array([0.3, -0.2, 0.1, 0.0, 0.4], np.float32)
    state = ctrl.init(a0, np.zeros(N_JOINTS))._replace(a_hat=jnp.asarray(A_HAT))
    _, new, info = _step(ctrl, _gains(sigma=0.7), state=state)
    _, s, Y = _eq6_np("sign")
    expected = A_HAT + 0.01 * (-0.5 * Y.T @ s - 0.7 * (A_HAT - a0))
    np.testing.assert_allclose(np.asarray(new.a_hat), expected, rtol=1e-5, atol=1e-7)
    assert int(info.fault) == 0
    # adaptation is on unless the caller says otherwise
    ref = Reference(q=jnp.asarray(REF_Q), qd=jnp.asarray(REF_QD), qdd=jnp.asarray(REF_QDD))
    _, by_default, _ = ctrl.step(
        _gains(sigma=0.7), None, state, jnp.asarray(Q), jnp.asarray(QD), ref
    )
    np.testing.assert_array_equal(np.asarray(by_default.a_hat), np.asarray(new.a_hat))


def test_controllers_compose_from_pieces():
    """``pd``/``neural_adaptive`` alone give eq. 4/6 unclipped; ``saturated`` clips to
    the position limits and to the rate limit from the last command; ``fault_guard``
    alone holds the last command unclipped; ``make_controller`` is the composition."""
    expected, _, _ = _eq6_np("sign")
    raw = controllers.neural_adaptive(_KnownRegressor(), switching="sign", dt=0.01)
    assert raw.adaptive and raw.limits is None
    theta, _, info = _step(raw, _gains())
    np.testing.assert_allclose(np.asarray(theta), expected, rtol=1e-5, atol=1e-6)
    assert not np.any(np.asarray(info.saturated))
    lower, upper = np.full(N_JOINTS, -0.05, np.float32), np.full(N_JOINTS, 0.3, np.float32)
    max_step = np.array([0.01, 1.0, 1.0], np.float32)
    limits = controllers.CommandLimits(
        lower=jnp.asarray(lower), upper=jnp.asarray(upper), max_step=jnp.asarray(max_step)
    )
    last = np.array([0.0, 0.1, 0.2], np.float32)
    for ctrl, command in (
        (
            controllers.saturated(controllers.pd(), limits),
            REF_Q - 0.2 * (Q - REF_Q) - 0.1 * (QD - REF_QD),
        ),
        (controllers.saturated(raw, limits), expected),
    ):
        state = ctrl.init(A_HAT, last)
        theta, new, info = _step(ctrl, _gains(), state=state)
        clipped = np.clip(np.clip(command, last - max_step, last + max_step), lower, upper)
        np.testing.assert_allclose(np.asarray(theta), clipped, rtol=1e-6)
        np.testing.assert_array_equal(np.asarray(info.saturated), clipped != command)
        np.testing.assert_array_equal(np.asarray(new.last_command), np.asarray(theta))
    # the guard alone: a non-finite measurement holds the last command as it was
    guarded = controllers.fault_guard(raw)
    state = guarded.init(A_HAT, np.array([5.0, -5.0, 0.0], np.float32))
    ref = Reference(q=jnp.asarray(REF_Q), qd=jnp.asarray(REF_QD), qdd=jnp.asarray(REF_QDD))
    q_bad = jnp.asarray(Q).at[0].set(jnp.nan)
    theta, new, info = guarded.step(_gains(), None, state, q_bad, jnp.asarray(QD), ref)
    np.testing.assert_array_equal(np.asarray(theta), [5.0, -5.0, 0.0])
    np.testing.assert_array_equal(np.asarray(new.a_hat), A_HAT)
    assert int(info.fault) == controllers.FAULT_BITS["measurement"]
    # make_controller = fault_guard(saturated(neural_adaptive(...), limits))
    made = controllers.make_controller(_KnownRegressor(), limits=limits, dt=0.01)
    composed = controllers.fault_guard(controllers.saturated(raw, limits))
    state = made.init(A_HAT, last)
    for a, b in zip(_step(made, _gains(), state), _step(composed, _gains(), state), strict=True):
        jax.tree_util.tree_map(
            lambda x, y: np.testing.assert_array_equal(np.asarray(x), np.asarray(y)), a, b
        )


# ---- the laws, one Euler step each, on hand-made signals -----------------------------


def _signals(s, Y):
    z = jnp.zeros_like(jnp.asarray(s))
    return Signals(e=z, edot=z, s=jnp.asarray(s), qd_r=z, qdd_r=z, Y=jnp.asarray(Y), command=z)


RNG = np.random.default_rng(0)
Y_LAW = RNG.normal(size=(N_JOINTS, 6)).astype(np.float32)
S_LAW = np.array([0.3, -0.2, 0.5], np.float32)
A0_LAW = RNG.normal(size=6).astype(np.float32)
DT = 0.01


def _one_step(modifications, a_hat, s=S_LAW, **gains):
    law = build_law(AdaptationConfig(modifications), adaptation_gains(**gains))
    state = law.init(jnp.asarray(A0_LAW))
    a, _, a_dot = adaptation.adapt(law, state, jnp.asarray(a_hat), _signals(s, Y_LAW), DT)
    return np.asarray(a), np.asarray(a_dot)


def _gradient_np(P, s=S_LAW):
    return -P * Y_LAW.T @ s


def test_gradient_law_with_a_matrix_gain():
    P = np.diag(np.linspace(0.1, 1.0, 6)).astype(np.float32)
    P[0, 1] = P[1, 0] = 0.05
    a, _ = _one_step((), A0_LAW, P=P)
    np.testing.assert_allclose(a, A0_LAW + DT * (-P @ Y_LAW.T @ S_LAW), rtol=1e-5, atol=1e-7)


def test_inverse_gain_quadratic_for_each_kind_of_gain():
    """``xᵀ P⁻¹ x`` (the Lyapunov value's ã term) for a scalar, diagonal and full P."""
    x = RNG.normal(size=6)
    full = np.diag(np.linspace(0.5, 2.0, 6))
    full[0, 1] = full[1, 0] = 0.3
    for P, Pm in (
        (0.4, 0.4 * np.eye(6)),
        (np.linspace(0.1, 1.0, 6), np.diag(np.linspace(0.1, 1.0, 6))),
        (full, full),
    ):
        got = float(
            adaptation.inverse_gain_quadratic(
                jnp.asarray(P, jnp.float32), jnp.asarray(x, jnp.float32)
            )
        )
        assert got == pytest.approx(float(x @ np.linalg.solve(Pm, x)), rel=1e-5)


def test_sigma_modification_leaks_toward_a0():
    a_hat = A0_LAW + 0.5
    a, _ = _one_step(("sigma",), a_hat, P=0.2, sigma=3.0)
    expected = a_hat + DT * (_gradient_np(0.2) - 3.0 * (a_hat - A0_LAW))
    np.testing.assert_allclose(a, expected, rtol=1e-5, atol=1e-6)


def test_normalised_law_divides_by_the_regressor_size_and_bounds_the_rate():
    """``â̇ = −P Yᵀ s / (1 + γ ‖Y‖²_F)``; the command's rate ``‖Y â̇‖ / ‖s‖`` then stays
    below ``P / γ`` however large the regressor (``‖Y Yᵀ s‖ ≤ ‖Y‖²_F ‖s‖``), where the
    paper's law grows with ``‖Y‖²``."""
    _, a_dot = _one_step(("normalised",), A0_LAW, P=0.05, gamma=2.0)
    size = float(np.sum(Y_LAW.astype(np.float64) ** 2))
    np.testing.assert_allclose(a_dot, _gradient_np(0.05) / (1 + 2.0 * size), rtol=1e-5)
    for scale in (1.0, 1e2, 1e4):
        Y = scale * Y_LAW
        law = build_law(AdaptationConfig(("normalised",)), adaptation_gains(P=0.05, gamma=2.0))
        a_dot, _ = law.update(
            jnp.zeros(6), law.init(jnp.asarray(A0_LAW)), None, _signals(S_LAW, Y), DT
        )
        rate = np.linalg.norm(Y @ np.asarray(a_dot)) / np.linalg.norm(S_LAW)
        assert rate <= 0.05 / 2.0
        paper = np.linalg.norm(Y @ _gradient_np(0.05)) / np.linalg.norm(S_LAW)
        assert paper > rate
    with pytest.raises(ValueError, match="gamma must be finite and >= 0"):
        adaptation_gains(gamma=-1.0)


def test_tail_gain_gives_the_last_parameter_per_joint_its_own_gain():
    """``tail_gain`` after the gradient law: ``â̇ = −diag(P, …, P, P_tail, …, P_tail) Yᵀ s``,
    the last ``n`` (the joints) entries at ``P_tail``, the rest as the gradient law's."""
    n = S_LAW.shape[0]
    _, a_dot = _one_step(("tail_gain",), A0_LAW, P=0.2, P_tail=3.0)
    gain = np.full(Y_LAW.shape[1], 0.2)
    gain[-n:] = 3.0
    np.testing.assert_allclose(a_dot, -gain * (Y_LAW.T @ S_LAW), rtol=1e-5, atol=1e-7)
    _, same = _one_step(("tail_gain",), A0_LAW, P=0.2, P_tail=0.2)
    np.testing.assert_allclose(same, _gradient_np(0.2), rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="tail gain P_tail must be finite and > 0"):
        adaptation_gains(P_tail=0.0)


@pytest.mark.parametrize("width, adapts", [(0.2, True), (2.0, False)])
def test_dead_zone_acts_only_inside_its_width(width, adapts):
    """‖s‖ = 0.62: a width of 0.2 lets the law act, a width of 2 stops it."""
    assert 0.2 < np.linalg.norm(S_LAW) < 2.0
    a, a_dot = _one_step(("dead_zone",), A0_LAW, P=0.3, dead_zone=width)
    expected = A0_LAW + DT * _gradient_np(0.3) if adapts else A0_LAW
    np.testing.assert_allclose(a, expected, rtol=1e-6, atol=1e-7)
    assert np.any(a_dot != 0) == adapts


def _project_np(a, a0, r):
    d = a - a0
    n = np.linalg.norm(d)
    return a0 + d * min(1.0, r / n)


@pytest.mark.parametrize(
    "order", [("projection",), ("projection", "sigma"), ("sigma", "projection")]
)
def test_projection_keeps_a_hat_in_the_ball_in_any_chain_order(order):
    """From the boundary of the ball, a step pointing out lands on the projection of
    the Euler step (σ's leak included where it is in the chain, whatever its place);
    a step pointing in is left alone."""
    r, P, sigma = 0.5, 2.0, 0.5
    leak = sigma if "sigma" in order else 0.0
    grad_step = DT * _gradient_np(P)
    for sign, projected in ((1.0, True), (-1.0, False)):
        a_hat = A0_LAW + sign * r * grad_step / np.linalg.norm(grad_step)  # on the boundary
        euler = a_hat + grad_step - DT * leak * (a_hat - A0_LAW)
        a, _ = _one_step(order, a_hat, P=P, radius=r, sigma=sigma)
        expected = _project_np(euler, A0_LAW, r) if projected else euler
        assert (np.linalg.norm(euler - A0_LAW) > r) == projected
        np.testing.assert_allclose(a, expected, rtol=1e-5, atol=1e-6)
        assert np.linalg.norm(a - A0_LAW) <= r * (1 + 1e-5)


# ---- the slow update's objective ----------------------------------------------------


@pytest.fixture(scope="module")
def small_net():
    net = networks.RegressorNetwork(
        networks.NetworkConfig(n_joints=N_JOINTS, width=8, conv_width=6, n_features=5)
    )
    stats = networks.InputStats(
        mean=jnp.asarray(RNG.normal(size=(4, N_JOINTS)) * 0.1, jnp.float32),
        std=jnp.asarray(1.0 + RNG.random(size=(4, N_JOINTS)), jnp.float32),
    )
    return net, net.init(jax.random.PRNGKey(3), stats=stats)


def _batch(n_samples=40, seed=1):
    rng = np.random.default_rng(seed)
    q, qd, qdd = (rng.normal(size=(n_samples, N_JOINTS)).astype(np.float32) for _ in range(3))
    y = rng.normal(size=(n_samples, N_JOINTS)).astype(np.float32)
    return q, qd, qdd, y


def _loss_np(w, w0, stats, a, q, qd, qdd, y, weights, prox, l2):
    mean, std = (np.asarray(x, np.float64) for x in (stats.mean, stats.std))
    Y = numpy_regressor(w, mean, std, qd, q, qd, qdd)
    err = np.sum((Y @ a - y) ** 2, axis=-1)
    mse = np.sum(weights * err) / max(np.sum(weights), 1.0) / y.shape[-1]
    sq = lambda t: sum(np.sum(x**2) for x in jax.tree_util.tree_leaves(t))  # noqa: E731
    return mse + prox * sq(jax.tree_util.tree_map(np.subtract, w, w0)) + l2 * sq(w)


H = 1e-5  # central-difference step


def test_slow_update_loss_and_gradient_by_hand(small_net):
    """Value of MSE + prox ‖w − w0‖² + l2 ‖w‖² at weights away from w0 (so every term
    counts), and its gradient along random directions against central differences
    of the NumPy loss in float64."""
    net, params = small_net
    stats = params.regressor["stats"]
    w0 = params.regressor["weights"]
    rng = np.random.default_rng(2)
    w = jax.tree_util.tree_map(lambda x: x + 0.1 * rng.normal(size=x.shape).astype(np.float32), w0)
    q, qd, qdd, y = _batch()
    x = jnp.stack([jnp.asarray(qd), jnp.asarray(q), jnp.asarray(qd), jnp.asarray(qdd)], axis=1)
    weights = (rng.random(q.shape[0]) > 0.3).astype(np.float32)
    a = np.asarray(params.a)
    gains = loops.slow_update_gains(learning_rate=1e-3, prox=0.3, l2=0.05)

    def ours(w):
        return loops.slow_update_loss(
            net, w, w0, stats, jnp.asarray(a), x, jnp.asarray(y), jnp.asarray(weights), gains
        )

    f64 = lambda t: jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), t)  # noqa: E731
    w64, w064 = f64(w), f64(w0)

    def ref(w):
        return _loss_np(w, w064, stats, a, q, qd, qdd, y, weights, 0.3, 0.05)

    np.testing.assert_allclose(float(ours(w)), ref(w64), rtol=1e-4)
    g = jax.grad(ours)(w)
    for k in range(3):
        d = jax.tree_util.tree_map(lambda v: rng.normal(size=v.shape), w64)
        plus = jax.tree_util.tree_map(lambda v, u: v + H * u, w64, d)
        minus = jax.tree_util.tree_map(lambda v, u: v - H * u, w64, d)
        fd = (ref(plus) - ref(minus)) / (2 * H)
        an = sum(
            float(np.sum(np.asarray(gi, np.float64) * di))
            for gi, di in zip(
                jax.tree_util.tree_leaves(g), jax.tree_util.tree_leaves(d), strict=True
            )
        )
        assert an == pytest.approx(fd, rel=2e-3), k


def _filled_buffer(net, params, n=200, capacity=256):
    """A buffer of ``n`` samples whose commands the network fits only roughly."""
    t = np.arange(n) * 0.01
    q = 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(N_JOINTS))
    qd = np.gradient(q, 0.01, axis=0)
    buf = loops.buffer_init(capacity, N_JOINTS)
    push = jax.jit(loops.buffer_push)
    for i in range(n):
        buf = push(buf, jnp.asarray(1.3 * q[i] + 0.1), jnp.asarray(q[i]), jnp.asarray(qd[i]), True)
    return buf


def test_slow_update_mse_of_a_single_usable_sample(small_net):
    """With one sample weighted (a buffer with a single usable sample), the buffer MSE
    is that sample's mean squared error over the joints, no more and no less."""
    net, params = small_net
    stats, w = params.regressor["stats"], params.regressor["weights"]
    q, qd, qdd, y = _batch(n_samples=6, seed=4)
    x = jnp.stack([jnp.asarray(qd), jnp.asarray(q), jnp.asarray(qd), jnp.asarray(qdd)], axis=1)
    weights = np.zeros(6, np.float32)
    weights[2] = 1.0
    a = np.asarray(params.a)
    ours = loops.buffer_mse(net, w, stats, jnp.asarray(a), x, jnp.asarray(y), jnp.asarray(weights))
    mean, std = (np.asarray(v, np.float64) for v in (stats.mean, stats.std))
    w64 = jax.tree_util.tree_map(lambda v: np.asarray(v, np.float64), w)
    Y = numpy_regressor(w64, mean, std, qd[2:3], q[2:3], qd[2:3], qdd[2:3])
    expected = np.mean((Y @ a - y[2:3]) ** 2)
    np.testing.assert_allclose(float(ours), expected, rtol=1e-4)
    # no usable sample at all: 0, not 0/0
    none = loops.buffer_mse(net, w, stats, jnp.asarray(a), x, jnp.asarray(y), jnp.zeros(6))
    assert float(none) == 0.0


def test_slow_update_needs_one_usable_sample_and_keeps_the_weights_without(small_net):
    """An empty buffer (an update due before any sample): rejected, the weights exactly
    the old ones. A window of exactly one usable sample (``2 edge + 1`` pushed): the
    update runs on it and is accepted."""
    net, params = small_net
    cfg = loops.SlowUpdateConfig(steps=5, batch_size=8, edge=3, require_improvement=False)
    run = jax.jit(
        lambda b: loops.slow_update(
            net,
            cfg,
            params.regressor,
            params.a,
            b,
            0.01,
            jax.random.PRNGKey(0),
            loops.slow_update_gains(1e-2, 0.0, 0.0),
        )
    )
    empty = loops.buffer_init(32, N_JOINTS)
    new, info = run(empty)
    assert not bool(info.accepted) and int(info.samples) == 0
    for got, old in zip(
        jax.tree_util.tree_leaves(new["weights"]),
        jax.tree_util.tree_leaves(params.regressor["weights"]),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(old))
    one = empty
    for i in range(2 * cfg.edge + 1):
        v = jnp.full(N_JOINTS, 0.1 * i, jnp.float32)
        one = loops.buffer_push(one, v + 0.2, v, jnp.full(N_JOINTS, 0.1), True)
    _, info = run(one)
    assert int(info.samples) == 1 and bool(info.accepted)
    assert float(info.weight_change) > 0


def test_prox_and_l2_shape_the_update(small_net):
    """The same update with a large pull toward the old weights moves them less; with a
    large L2 weight the new weights are smaller than the old."""
    net, params = small_net
    buf = _filled_buffer(net, params)
    cfg = loops.SlowUpdateConfig(steps=30, batch_size=64, require_improvement=False)
    run = jax.jit(
        lambda g: loops.slow_update(
            net, cfg, params.regressor, params.a, buf, 0.01, jax.random.PRNGKey(0), g
        )
    )
    free = run(loops.slow_update_gains(1e-2, 0.0, 0.0))
    held = run(loops.slow_update_gains(1e-2, 1e3, 0.0))
    shrunk = run(loops.slow_update_gains(1e-2, 0.0, 1e2))
    assert float(held[1].weight_change) < 0.2 * float(free[1].weight_change)
    norm = lambda p: float(optax_norm(p["weights"]))  # noqa: E731
    assert norm(shrunk[0]) < 0.9 * norm(params.regressor)
    assert norm(free[0]) > 0.9 * norm(params.regressor)
    assert float(free[1].mse_after) < float(free[1].mse_before)


def optax_norm(tree):
    return np.sqrt(sum(float(np.sum(np.square(x))) for x in jax.tree_util.tree_leaves(tree)))
