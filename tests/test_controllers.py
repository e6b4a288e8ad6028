"""Controllers and adaptation laws: finite, shape-correct, jit and vmap; clear errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import nacjax
from nacjax import adaptation, controllers, loops, networks, references

LAWS = {
    "paper": (),
    "sigma": ("sigma",),
    "dead_zone": ("dead_zone",),
    "projection": ("projection",),
    "all": ("sigma", "dead_zone", "projection"),
}


def _setup(n, switching, law):
    net = networks.RegressorNetwork(
        networks.NetworkConfig(n_joints=n, width=16, conv_width=8, n_features=12)
    )
    params = net.init(jax.random.PRNGKey(n))
    ctrl = controllers.make_controller(
        net,
        switching=switching,
        adaptation=adaptation.AdaptationConfig(LAWS[law]),
        limits=controllers.CommandLimits(
            lower=-jnp.ones(n), upper=jnp.ones(n), max_step=0.05 * jnp.ones(n)
        ),
    )
    gains = controllers.Gains(
        pd=controllers.pd_gains(n),
        adaptive=controllers.adaptive_gains(n, lam=2.0, ks=0.1, k=0.01),
        adaptation=adaptation.adaptation_gains(P=0.5, sigma=0.1, dead_zone=0.01, radius=0.5),
    )
    return net, params, ctrl, gains


@pytest.mark.parametrize(
    "n, switching, law",
    [(1, "sign", "paper"), (7, "saturation", "sigma"), (1, "saturation", "dead_zone")]
    + [(7, "sign", "projection"), (7, "saturation", "all"), (1, "sign", "all")],
)
def test_step_is_finite_and_shape_correct_under_jit_and_vmap(n, switching, law):
    """Shapes and finiteness under jit and vmap (each law's values are checked against
    its formula in ``test_control_references.py``)."""
    net, params, ctrl, gains = _setup(n, switching, law)
    state = ctrl.init(params.a, jnp.zeros(n))
    B = 5
    key = jax.random.PRNGKey(0)
    q, qd, qdes = (jax.random.normal(k, (B, n)) for k in jax.random.split(key, 3))
    ref = controllers.Reference(q=qdes, qd=jnp.zeros((B, n)), qdd=jnp.ones((B, n)))

    def one(q, qd, ref):
        return ctrl.step(gains, params.regressor, state, q, qd, ref, True)

    theta_m, new_state, info = jax.jit(jax.vmap(one))(q, qd, ref)
    assert theta_m.shape == (B, n)
    assert new_state.a_hat.shape == (B, 12)
    assert info.signals.Y.shape == (B, n, 12)
    for leaf in jax.tree_util.tree_leaves((theta_m, new_state, info)):
        assert np.all(np.isfinite(np.asarray(leaf, dtype=np.float64)))
    assert np.all(np.abs(np.asarray(theta_m)) <= 0.05 + 1e-6)  # rate limit from the last command 0
    if "projection" in LAWS[law]:
        assert np.all(
            np.linalg.norm(np.asarray(new_state.a_hat) - np.asarray(params.a), axis=-1)
            <= 0.5 + 1e-5
        )


def test_adaptation_law_is_the_papers():
    """One step of the default law is â + Δt (−P Yᵀ s), and nothing when off."""
    net, params, _, gains = _setup(3, "sign", "paper")
    ctrl = controllers.make_controller(net, dt=0.01)
    state = ctrl.init(params.a, jnp.zeros(3))
    q, qd = jnp.array([0.1, -0.2, 0.05]), jnp.array([0.3, 0.0, -0.1])
    ref = controllers.Reference(q=jnp.zeros(3), qd=jnp.zeros(3), qdd=jnp.zeros(3))
    _, new, info = ctrl.step(gains, params.regressor, state, q, qd, ref, True)
    s = qd + 2.0 * q
    np.testing.assert_allclose(info.signals.s, s, rtol=1e-6)
    expected = params.a - 0.01 * 0.5 * info.signals.Y.T @ s
    np.testing.assert_allclose(new.a_hat, expected, rtol=1e-5, atol=1e-7)
    _, off, _ = ctrl.step(gains, params.regressor, state, q, qd, ref, False)
    np.testing.assert_array_equal(off.a_hat, params.a)


def test_matrix_gain_equals_scalar_times_identity():
    net, params, ctrl, gains = _setup(2, "saturation", "paper")
    state = ctrl.init(params.a, jnp.zeros(2))
    ref = controllers.Reference(q=jnp.zeros(2), qd=jnp.zeros(2), qdd=jnp.zeros(2))
    args = (jnp.array([0.2, 0.1]), jnp.array([0.1, -0.3]), ref, True)
    _, a1, _ = ctrl.step(gains, params.regressor, state, *args)
    g2 = gains.replace(adaptation=adaptation.adaptation_gains(P=0.5 * np.eye(12)))
    _, a2, _ = ctrl.step(g2, params.regressor, state, *args)
    np.testing.assert_allclose(a1.a_hat, a2.a_hat, rtol=1e-6)


def test_saturation_is_reported():
    limits = controllers.CommandLimits(
        lower=-jnp.ones(2), upper=jnp.ones(2), max_step=jnp.full(2, 0.1)
    )
    out, active = controllers.saturate(limits, jnp.array([5.0, 0.05]), jnp.zeros(2))
    np.testing.assert_allclose(out, [0.1, 0.05])
    np.testing.assert_array_equal(active, [True, False])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: controllers.pd_gains(7, k1=-0.2), "gain K1 must be >= 0"),
        (
            lambda: controllers.pd_gains(7, k2=np.ones(3)),
            r"gain K2 must be a scalar or have shape \(7,\)",
        ),
        (lambda: controllers.adaptive_gains(7, lam=0.0), "gain Lambda must be > 0"),
        (lambda: controllers.adaptive_gains(7, ks=np.nan), "gain Ks must be finite"),
        (lambda: adaptation.adaptation_gains(P=-1.0), "P must be > 0"),
        (lambda: adaptation.adaptation_gains(P=np.diag([1.0, -1.0])), "positive definite"),
        (lambda: adaptation.adaptation_gains(P=np.array([[1.0, 2.0], [0.0, 1.0]])), "symmetric"),
        (lambda: adaptation.adaptation_gains(sigma=-0.1), "sigma must be"),
        (lambda: adaptation.adaptation_gains(radius=0.0), "radius must be"),
        (lambda: adaptation.adaptation_gains(dead_zone=-0.1), "dead-zone width must be"),
        (lambda: adaptation.AdaptationConfig(("leaky",)), "unknown adaptation modification"),
        (lambda: controllers.make_controller(None, kind="lqr"), "controller kind must be one of"),
        (lambda: controllers.make_controller(None, switching="tanh"), "switching must be one of"),
    ],
)
def test_bad_gains_give_clear_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_pd_tracks_a_slow_sinusoid_on_baxter(baxter):
    """Closed-loop PD on the arm: bounded error.

    K1 is the paper's 0.2; K2 is 0: through the 100 Hz zero-order hold, derivative
    action of K2 >= 0.01 (k_p K2 against the light elbow and wrist links) makes the
    simulated arm unstable; see docs/traps.md on the paper's gains."""
    ctrl = controllers.make_controller(
        None, kind="pd", limits=controllers.limits_from_plant(baxter), dt=baxter.control_dt
    )
    ref = references.random_sinusoids(0, baxter.joint_range, freq_range=(0.1, 0.2), fill=0.3)
    q0 = ref(0.0).q
    inputs = loops.make_inputs(
        baxter,
        ref,
        controllers.default_gains(7).replace(pd=controllers.pd_gains(7, 0.2, 0.0)),
        q0=q0,
    )
    run = nacjax.jit(loops.make_rollout(baxter, ctrl, loops.LoopConfig(n_ticks=300)))
    _, log = run(inputs)
    e = np.abs(np.asarray(log.e))
    assert np.all(np.isfinite(e))
    assert e.max() < 0.15  # gravity sag (G / 1.2 k_p ~ 0.06 rad on s1) plus lag
    assert not np.asarray(log.saturated).any()
    assert np.abs(np.asarray(log.q_d) - np.asarray(log.q_d)[0]).max() > 0.05  # it moved


def test_saturation_is_on_by_default_for_a_plant(baxter):
    ctrl = controllers.make_controller(None, kind="pd", plant=baxter)
    assert ctrl.dt == baxter.control_dt
    np.testing.assert_allclose(ctrl.limits.lower, np.asarray(baxter.joint_range)[:, 0])
    np.testing.assert_allclose(
        ctrl.limits.max_step, np.asarray(baxter.velocity_limit) * baxter.control_dt
    )
    state = ctrl.init(jnp.zeros(1), jnp.zeros(7))
    ref = controllers.Reference(q=jnp.full(7, 3.0), qd=jnp.zeros(7), qdd=jnp.zeros(7))
    theta_m, _, info = ctrl.step(
        controllers.default_gains(7), None, state, jnp.zeros(7), jnp.zeros(7), ref
    )
    assert bool(info.saturated.all())
    assert np.all(np.abs(np.asarray(theta_m)) <= np.asarray(ctrl.limits.max_step) + 1e-7)


def test_limits_from_plant_margin_and_no_rate_limit(baxter):
    rng = np.asarray(baxter.joint_range)
    lim = controllers.limits_from_plant(baxter, margin=0.1, rate=False)
    np.testing.assert_allclose(lim.lower, rng[:, 0] + 0.1, rtol=1e-6)
    np.testing.assert_allclose(lim.upper, rng[:, 1] - 0.1, rtol=1e-6)
    assert np.all(np.isinf(np.asarray(lim.max_step)))
    far = jnp.asarray(rng[:, 1] + 1.0)
    out, active = controllers.saturate(lim, far, jnp.zeros(7))
    np.testing.assert_allclose(out, rng[:, 1] - 0.1, rtol=1e-6)  # no rate limit: straight there
    assert bool(active.all())
    with pytest.raises(ValueError, match="empty joint range"):
        controllers.limits_from_plant(baxter, margin=10.0)


def test_realtime_step_gives_the_steps_commands_and_keeps_its_state():
    """The lean call path (the state and the weights one vector each) against
    ``Controller.step`` tick by tick, across a swap of the regressor's weights that
    compiles nothing."""
    n = 2
    net, params, ctrl, gains = _setup(n, "saturation", "all")
    other = net.init(jax.random.PRNGKey(99)).regressor
    rng = np.random.default_rng(0)
    # small errors on the even ticks (the command within its rate limit), large on the odd
    ticks = [
        [rng.normal(0, 0.5 if k % 2 else 0.01, n).astype(np.float32) for _ in range(5)]
        for k in range(12)
    ]
    state = ctrl.init(params.a, jnp.asarray(ticks[0][0]))
    rt = controllers.RealtimeStep(ctrl, gains, params.regressor, state)
    step = nacjax.jit(ctrl.step)
    regressor, saturated_ticks = params.regressor, 0  # joint-ticks at a limit
    for k, (q, qd, rq, rqd, rqdd) in enumerate(ticks):
        if k == 6:  # a slow update's new weights: the state carries on
            regressor = other
            rt.set_regressor(other)
        ref = controllers.Reference(q=jnp.asarray(rq), qd=jnp.asarray(rqd), qdd=jnp.asarray(rqdd))
        want, state, info = step(gains, regressor, state, jnp.asarray(q), jnp.asarray(qd), ref)
        got = rt(q, qd, rq, rqd, rqdd)
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=1e-6)
        np.testing.assert_array_equal(rt.saturated, np.asarray(info.saturated))
        assert rt.fault == int(info.fault) == 0
        saturated_ticks += int(np.sum(rt.saturated))
    np.testing.assert_allclose(np.asarray(rt.state.a_hat), np.asarray(state.a_hat), atol=1e-6)
    assert 0 < saturated_ticks < n * len(ticks)  # flags compared both ways
    assert rt._tick._cache_size() == 1  # the swap compiled nothing
    with pytest.raises(ValueError, match=r"must each have shape \(2,\)"):
        rt(np.zeros(3), *ticks[0][1:])
    with pytest.raises(ValueError, match="not the same network"):
        rt.set_regressor(jax.tree_util.tree_map(lambda x: x[..., :1], other))


def test_realtime_step_switches_adaptation_per_call_as_the_loop_does():
    """``adapt=None``: each call says whether ``â`` adapts (the scenario's switch-on
    time), against ``Controller.step`` with the same switch."""
    n = 2
    net, params, ctrl, gains = _setup(n, "saturation", "all")
    rng = np.random.default_rng(1)
    ticks = [[rng.normal(0, 0.05, n).astype(np.float32) for _ in range(5)] for _ in range(8)]
    state = ctrl.init(params.a, jnp.asarray(ticks[0][0]))
    rt = controllers.RealtimeStep(ctrl, gains, params.regressor, state, adapt=None)
    step = nacjax.jit(ctrl.step)
    for k, (q, qd, rq, rqd, rqdd) in enumerate(ticks):
        on = k >= 4
        ref = controllers.Reference(q=jnp.asarray(rq), qd=jnp.asarray(rqd), qdd=jnp.asarray(rqdd))
        want, state, _ = step(
            gains, params.regressor, state, jnp.asarray(q), jnp.asarray(qd), ref, on
        )
        np.testing.assert_allclose(np.asarray(rt(q, qd, rq, rqd, rqdd, adapt=on)), want, atol=1e-6)
        np.testing.assert_allclose(np.asarray(rt.state.a_hat), np.asarray(state.a_hat), atol=1e-6)
    assert not np.allclose(np.asarray(state.a_hat), np.asarray(params.a))  # it did adapt
