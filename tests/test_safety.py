"""Property tests: whatever the control step is given, the command is finite, inside the
joint limits and inside the rate limit; faults are flagged; good input brings it back.

Random valid inputs and inputs with NaN / Inf measurements or references, references
far outside the joint limits, huge or non-finite â and non-finite network weights,
for both controllers and every adaptation law. (Remove the fault handling in
the controller's ``step`` and these fail.)
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nacjax import controllers, networks
from nacjax.adaptation import AdaptationConfig, adaptation_gains
from nacjax.controllers import FAULT_BITS, CommandLimits, Reference

N_JOINTS = 2
LOWER = np.array([-1.0, -2.0], np.float32)
UPPER = np.array([1.5, 0.5], np.float32)
STEP = np.array([0.05, 0.02], np.float32)
LIMITS = CommandLimits(
    lower=jnp.asarray(LOWER), upper=jnp.asarray(UPPER), max_step=jnp.asarray(STEP)
)
LAWS = [(), ("sigma",), ("dead_zone",), ("projection",), ("sigma", "dead_zone", "projection")]
NET = networks.RegressorNetwork(
    networks.NetworkConfig(n_joints=N_JOINTS, width=8, conv_width=8, n_features=6)
)
PARAMS = NET.init(jax.random.PRNGKey(0))
GAINS = controllers.Gains(
    pd=controllers.pd_gains(N_JOINTS),
    adaptive=controllers.adaptive_gains(N_JOINTS, lam=2.0, ks=0.1, k=0.01),
    adaptation=adaptation_gains(P=0.5, sigma=0.1, dead_zone=0.01, radius=10.0),
)


@functools.cache
def _step(kind: str, laws: tuple):
    ctrl = controllers.make_controller(
        NET, kind=kind, adaptation=AdaptationConfig(laws), limits=LIMITS, dt=0.01
    )

    def f(reg, state, q, qd, rq, rqd, rqdd):
        return ctrl.step(GAINS, reg, state, q, qd, Reference(rq, rqd, rqdd), True)

    return ctrl, jax.jit(f)


special = st.sampled_from([np.nan, np.inf, -np.inf, 1e30, -1e30])
value = st.one_of(st.floats(-3, 3, width=32), special)
vec = st.lists(value, min_size=N_JOINTS, max_size=N_JOINTS).map(lambda x: np.asarray(x, np.float32))
good_vec = st.lists(st.floats(-1, 1, width=32), min_size=N_JOINTS, max_size=N_JOINTS).map(
    lambda x: np.asarray(x, np.float32)
)


def _check_command(theta, last):
    theta = np.asarray(theta)
    assert np.all(np.isfinite(theta))
    assert np.all(theta >= LOWER - 1e-6) and np.all(theta <= UPPER + 1e-6)
    assert np.all(np.abs(theta - last) <= STEP + 1e-5)


@pytest.mark.parametrize("kind", ["pd", "adaptive"])
@pytest.mark.parametrize("laws", LAWS, ids=lambda x: "+".join(x) or "paper")
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    q=vec,
    qd=vec,
    rq=vec,
    rqd=vec,
    rqdd=vec,
    a_scale=st.sampled_from([1.0, 1e6, np.nan]),
    bad_weights=st.booleans(),
    last=good_vec,
)
def test_the_command_is_always_finite_limited_and_rate_limited(
    kind, laws, q, qd, rq, rqd, rqdd, a_scale, bad_weights, last
):
    ctrl, step = _step(kind, laws)
    last = np.clip(last, LOWER, UPPER)
    state = ctrl.init(PARAMS.a * a_scale, jnp.asarray(last))
    reg = PARAMS.regressor
    if bad_weights:
        reg = {**reg, "weights": jax.tree_util.tree_map(lambda w: w * jnp.nan, reg["weights"])}
    theta, new_state, info = step(reg, state, q, qd, rq, rqd, rqdd)
    _check_command(theta, last)
    fault = int(info.fault)
    inputs_bad = not (np.isfinite(q).all() and np.isfinite(qd).all())
    if inputs_bad:
        assert fault & FAULT_BITS["measurement"]
    if not (np.isfinite(rq).all() and np.isfinite(rqd).all() and np.isfinite(rqdd).all()):
        assert fault & FAULT_BITS["reference"]
    if fault:
        # a fault holds the last command and leaves â alone (XLA flushes denormals);
        # the held command is reported saturated on every joint and â̇ as 0
        np.testing.assert_allclose(np.asarray(theta), last, rtol=0, atol=1e-37)
        np.testing.assert_array_equal(np.asarray(new_state.a_hat), np.asarray(state.a_hat))
        assert bool(np.all(np.asarray(info.saturated)))
        np.testing.assert_array_equal(np.asarray(info.a_dot), 0.0)
    if kind == "adaptive" and (bad_weights or not np.isfinite(a_scale)):
        assert fault  # a non-finite network or â never gives a command
    clean = all(np.all(np.abs(v) <= 3) for v in (q, qd, rq, rqd, rqdd))
    if clean and a_scale == 1.0 and not bad_weights:
        # good input: no fault, and the command is the law's, saturated (not the held one)
        assert fault == 0
        lo, hi = np.maximum(LOWER, last - STEP), np.minimum(UPPER, last + STEP)
        expected = np.clip(np.asarray(info.signals.command), lo, hi)
        np.testing.assert_allclose(np.asarray(theta), expected, rtol=1e-6, atol=1e-7)
        if kind == "pd":
            np.testing.assert_allclose(
                np.asarray(info.signals.command),
                rq - 0.2 * (q - rq) - 0.1 * (qd - rqd),
                rtol=1e-5,
                atol=1e-6,
            )


@pytest.mark.parametrize("kind", ["pd", "adaptive"])
def test_it_recovers_when_the_input_is_good_again(kind):
    ctrl, step = _step(kind, ())
    state = ctrl.init(PARAMS.a, jnp.zeros(N_JOINTS))
    ref = (np.full(2, 0.3, np.float32), np.zeros(2, np.float32), np.zeros(2, np.float32))
    bad = np.array([np.nan, 0.0], np.float32)
    theta, state, info = step(PARAMS.regressor, state, bad, np.zeros(2, np.float32), *ref)
    assert int(info.fault) == FAULT_BITS["measurement"]
    np.testing.assert_array_equal(np.asarray(theta), np.zeros(2))
    for _ in range(30):
        theta, state, info = step(
            PARAMS.regressor, state, np.zeros(2, np.float32), np.zeros(2, np.float32), *ref
        )
        assert int(info.fault) == 0
    # tracking a reference at 0.3 from rest: the command has moved toward it, rate-limited
    assert np.all(np.asarray(theta) > 0.05)


def test_a_non_finite_adaptation_from_good_input_keeps_the_old_a_hat():
    """Finite measurements, reference and command, but an ``â`` update that is not
    finite (an infinite gain ``P``): the law's command goes out, ``â`` and the law's
    state stay as they were, and the fault says adaptation and nothing else."""
    ctrl = controllers.make_controller(
        NET, kind="adaptive", adaptation=AdaptationConfig(()), limits=LIMITS, dt=0.01
    )
    gains = GAINS.replace(adaptation=GAINS.adaptation.replace(P=jnp.float32(jnp.inf)))
    state = ctrl.init(PARAMS.a, jnp.zeros(N_JOINTS))
    q, zero = np.array([0.2, -0.1], np.float32), np.zeros(N_JOINTS, np.float32)
    ref = Reference(zero, zero, zero)
    # traced, so the gain's own check (finite P) does not see it
    step = jax.jit(lambda g, s: ctrl.step(g, PARAMS.regressor, s, q, zero, ref, True))
    theta, new, info = step(gains, state)
    assert int(info.fault) == FAULT_BITS["adaptation"]
    np.testing.assert_array_equal(np.asarray(new.a_hat), np.asarray(state.a_hat))
    lo, hi = np.maximum(LOWER, -STEP), np.minimum(UPPER, STEP)
    expected = np.clip(np.asarray(info.signals.command), lo, hi)
    np.testing.assert_allclose(np.asarray(theta), expected, rtol=1e-6, atol=1e-7)
    assert np.all(np.isfinite(np.asarray(theta)))
