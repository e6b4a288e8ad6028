"""The C++ control step against ``Controller.step``: tick by tick, over the networks'
shapes, the laws, the forms, saturation and the fault guard, and its tanh against
float64's."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import nacjax
from nacjax import adaptation, controllers, networks
from nacjax.controllers import native

pytestmark = pytest.mark.skipif(
    not native.usable(), reason="no C++ compiler: the loops use the XLA step"
)


def test_its_tanh_is_within_four_tenths_of_a_millionth_of_float64s():
    x = np.concatenate([np.linspace(-12, 12, 400_001), [0.0, 1e-30, -1e-30, 9.0, -9.0, 50.0]])
    y = native.tanh(x.astype(np.float32))
    want = np.tanh(x.astype(np.float32).astype(np.float64))
    assert np.abs(y - want).max() < 4e-7
    np.testing.assert_array_equal(y, -native.tanh(-x.astype(np.float32)))  # odd
    assert np.all(np.abs(y) <= 1.0)


def _network(n, **kw):
    cfg = dict(n_joints=n, width=16, conv_width=8, n_features=12) | kw
    net = networks.RegressorNetwork(networks.NetworkConfig(**cfg))
    params = net.init(jax.random.PRNGKey(n + len(kw)))
    stats = networks.InputStats(
        mean=jnp.full((4, n), 0.1), std=jnp.linspace(0.5, 2.0, 4 * n).reshape(4, n)
    )
    regressor = {"weights": params.regressor["weights"], "stats": stats}
    return net, networks.NetworkParams(regressor=regressor, a=params.a)


def _gains(n, big_n, P_kind="scalar", **law):
    P = {"scalar": law.pop("P", 0.5), "diagonal": np.linspace(0.2, 1.0, big_n), "matrix": None}[
        P_kind
    ]
    if P is None:
        m = np.random.default_rng(3).normal(size=(big_n, big_n))
        P = 0.05 * (m @ m.T) + 0.3 * np.eye(big_n)
    law = dict(sigma=0.1, dead_zone=0.02, radius=0.3) | law
    return controllers.Gains(
        pd=controllers.pd_gains(n, k1=np.linspace(0.1, 0.3, n), k2=0.05),
        adaptive=controllers.adaptive_gains(n, lam=np.linspace(2, 5, n), ks=0.1, k=0.02),
        adaptation=adaptation.adaptation_gains(P=P, **law),
    )


def _limits(n):
    return controllers.CommandLimits(
        lower=-jnp.ones(n), upper=jnp.ones(n), max_step=0.05 * jnp.ones(n)
    )


def _ticks(n, count, seed=0):
    """Inputs with small errors on even ticks, large on odd (limits both hit and not)."""
    rng = np.random.default_rng(seed)
    return [
        [rng.normal(0, 0.6 if k % 2 else 0.02, n).astype(np.float32) for _ in range(5)]
        for k in range(count)
    ]


def _compare(ctrl, gains, params, ticks, *, adapt=None, swap=None):
    """Both steps over ``ticks``; ``adapt``: per tick, or None (always on); ``swap``:
    ``(tick, regressor)``. Returns the saturated joint-ticks and the fault bits seen."""
    state = ctrl.init(params.a, jnp.asarray(ticks[0][0]))
    got = native.NativeStep(ctrl, gains, params.regressor, state, adapt=None)
    step, regressor, saturated, faults = nacjax.jit(ctrl.step), params.regressor, 0, 0
    for k, (q, qd, rq, rqd, rqdd) in enumerate(ticks):
        if swap is not None and k == swap[0]:
            regressor = swap[1]
            got.set_regressor(got.flat_regressor(swap[1]))
        on = True if adapt is None else bool(adapt[k])
        ref = controllers.Reference(q=jnp.asarray(rq), qd=jnp.asarray(rqd), qdd=jnp.asarray(rqdd))
        want, state, info = step(gains, regressor, state, jnp.asarray(q), jnp.asarray(qd), ref, on)
        theta = got(q, qd, rq, rqd, rqdd, adapt=on)
        np.testing.assert_allclose(theta, np.asarray(want), rtol=2e-5, atol=2e-5, err_msg=f"{k}")
        np.testing.assert_array_equal(got.saturated, np.asarray(info.saturated), err_msg=f"{k}")
        assert got.fault == int(info.fault), k
        mine = got.host_state()
        np.testing.assert_allclose(mine.a_hat, np.asarray(state.a_hat), rtol=1e-4, atol=2e-5)
        np.testing.assert_allclose(mine.last_command, np.asarray(state.last_command), atol=2e-5)
        assert jax.tree_util.tree_structure(mine) == jax.tree_util.tree_structure(state)
        saturated += int(np.sum(got.saturated))
        faults |= got.fault
    return saturated, faults


CASES = {
    "mimo-paper-normalised": (3, {"position_feature": True}, "saturation", "paper", ("normalised",), "scalar"),
    "mimo-desired-one-pass": (2, {"symmetric_velocity": False, "activation": "relu"}, "sign", "desired", ("sigma", "dead_zone", "projection"), "diagonal"),
    "siso-projection-first": (1, {"position_feature": True}, "sign", "paper", ("projection", "normalised", "sigma"), "matrix"),
    "mimo-no-law-modification": (7, {}, "saturation", "paper", (), "scalar"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_native_step_is_the_controllers_step_tick_by_tick(case):
    n, net_kw, switching, form, mods, P_kind = CASES[case]
    net, params = _network(n, **net_kw)
    ctrl = controllers.make_controller(
        net,
        switching=switching,
        adaptation=adaptation.AdaptationConfig(mods),
        limits=_limits(n),
        dt=0.01,
        form=form,
    )
    gains = _gains(n, params.a.size, P_kind)
    other = net.init(jax.random.PRNGKey(99)).regressor
    other = {"weights": other["weights"], "stats": params.regressor["stats"]}
    adapt = [k >= 2 for k in range(14)]  # the switch as a scenario's adapt_on time
    saturated, faults = _compare(ctrl, gains, params, _ticks(n, 14), adapt=adapt, swap=(7, other))
    assert 0 < saturated < n * 14 and faults == 0  # flags compared both ways


@pytest.mark.parametrize("activation", ["elu", "gelu", "softplus", "sigmoid", "swish"])
def test_every_activation_has_its_native_form(activation):
    net, params = _network(2, activation=activation)
    ctrl = controllers.make_controller(net, limits=_limits(2), dt=0.01)
    _compare(ctrl, _gains(2, params.a.size), params, _ticks(2, 4))


def test_the_pd_baseline_and_an_unguarded_controller_run_natively():
    net, params = _network(2)
    pd = controllers.make_controller(net, kind="pd", limits=_limits(2), dt=0.01)
    _compare(pd, _gains(2, params.a.size), params, _ticks(2, 6))
    bare = controllers.neural_adaptive(net, adaptation.AdaptationConfig(("normalised",)))
    _compare(bare, _gains(2, params.a.size), params, _ticks(2, 6))


def test_faults_hold_the_last_command_as_the_fault_guard_does():
    """A non-finite measurement, reference, weight or adaptation step: the same held
    command, fault bits and kept ``â`` as ``fault_guard``."""
    n = 2
    net, params = _network(n)
    ctrl = controllers.make_controller(net, limits=_limits(n), dt=0.01)
    gains = _gains(n, params.a.size)
    ticks = _ticks(n, 10, seed=4)
    ticks[2][0] = np.array([np.nan, 0.1], np.float32)  # measurement
    ticks[4][3] = np.array([0.0, np.inf], np.float32)  # reference
    bits = controllers.FAULT_BITS
    assert _compare(ctrl, gains, params, ticks)[1] == bits["measurement"] | bits["reference"]
    broken = jax.tree_util.tree_map(lambda x: x * np.float32(np.nan), params.regressor)
    assert _compare(ctrl, gains, params, ticks[5:], swap=(1, broken))[1] == bits["command"]
    huge = _gains(n, params.a.size, P=3e38)
    assert _compare(ctrl, huge, params, ticks[5:8])[1] == bits["adaptation"]


@pytest.mark.parametrize(
    ("bound", "limit_ticks", "mods"), [(0.5, 100, ("sigma",)), (10.0, 2, ("normalised",))]
)
def test_the_supervisor_takes_over_natively_as_it_does_in_the_controllers_step(
    bound, limit_ticks, mods
):
    """Tripped by the error bound (small errors for 6 ticks, then large) or by ticks in a
    row at a limit: the same PD command, reset ``â``, fault bit and state as
    ``supervised``, tick by tick, before and after it trips."""
    n = 3
    net, params = _network(n)
    ctrl = controllers.make_controller(
        net,
        adaptation=adaptation.AdaptationConfig(mods),
        limits=_limits(n),
        dt=0.01,
        supervisor=(bound, limit_ticks),
    )
    ticks = _ticks(n, 16, seed=5)
    for k in range(6):  # small errors, nothing at a limit, at first
        ticks[k] = [0.01 * x for x in ticks[k]]
    state = ctrl.init(params.a, jnp.asarray(ticks[0][0]))
    assert (
        native.realtime_step(ctrl, _gains(n, params.a.size), params.regressor, state).backend
        == "native"
    )
    _, faults = _compare(ctrl, _gains(n, params.a.size), params, ticks)
    assert faults & controllers.FAULT_SUPERVISOR


def test_what_it_cannot_compute_falls_back_to_xla_and_says_why():
    net, params = _network(2)
    ctrl = controllers.make_controller(net, limits=_limits(2), dt=0.01)
    state = ctrl.init(params.a, jnp.zeros(2))
    gains = _gains(2, params.a.size)
    custom = controllers.Controller(init=ctrl.init, step=ctrl.step, dt=0.01, network=net)
    said = []
    step = native.realtime_step(custom, gains, params.regressor, state, say=said.append)
    assert step.backend == "xla" and "not built by make_controller" in said[0]
    with pytest.raises(native.NotNative, match="not built by make_controller"):
        native.realtime_step(custom, gains, params.regressor, state, backend="native")
    assert native.realtime_step(ctrl, gains, params.regressor, state).backend == "native"
    assert (
        native.realtime_step(ctrl, gains, params.regressor, state, backend="xla").backend == "xla"
    )
    with pytest.raises(ValueError, match="not the same network"):
        native.NativeStep(ctrl, gains, params.regressor, state).set_regressor(
            jax.tree_util.tree_map(lambda x: x[..., :1], params.regressor)
        )
    with pytest.raises(ValueError, match=r"must each have shape \(2,\)"):
        native.NativeStep(ctrl, gains, params.regressor, state)(np.zeros(3), *[np.zeros(2)] * 4)
