"""A new adaptation law is one small law and one registration: e-modification
(Narendra & Annaswamy 1987), ``â̇ ← â̇ − ν ‖s‖ (â − a0)``, defined here and registered
with its own gains, is built by ``build_law``, stepped under ``jit`` against its defining
equation, batched over its traced gain, lowered from a scenario's section that declares
its leaf, and run in a short closed loop on the pendulum."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from nacjax import adaptation, controllers, loops, networks, references
from nacjax.adaptation import AdaptationConfig, adaptation_gains, build_law, gain, register_law
from nacjax.adaptation import registry as law_registry
from nacjax.adaptation.laws import AnchorState
from nacjax.scenario.common import ConfigError, traced
from nacjax.scenario.fields import leaves, with_overrides
from nacjax.scenario.sections import LawSection


@struct.dataclass
class EModificationGains:
    """e-modification's rate ``ν`` (1/rad, >= 0)."""

    nu: jnp.ndarray = gain(0.0, what="e-modification nu")


def e_modification(nu) -> adaptation.AdaptationLaw:
    """``â̇ ← â̇ − ν ‖s‖ (â − a0)``: a leak toward ``a0`` that fades with the error."""
    adaptation.check_gains(EModificationGains(nu=nu))

    def init(a0):
        return AnchorState(a0=jnp.asarray(a0))

    def update(a_dot, state, a_hat, signals, dt):
        return a_dot - nu * jnp.linalg.norm(signals.s) * (a_hat - state.a0), state

    return adaptation.AdaptationLaw(init, update)


@pytest.fixture
def e_mod():
    """The law registered for one test (a plugin registers it when imported), and a law
    section that declares its gain's leaf."""
    assert "e_modification" not in adaptation.MODIFICATIONS
    register_law("e_modification", EModificationGains, lambda g: e_modification(g.nu))

    @dataclasses.dataclass(frozen=True)
    class ELaw(LawSection):
        nu: float = traced(
            law_registry.default_gain("nu"), at="inputs.gains.adaptation.nu", tune=True
        )

    yield ELaw
    del law_registry.LAWS["e_modification"]


def _signals(rng, n=2, N=5):
    z = jnp.zeros(n)
    Y = jnp.asarray(rng.normal(size=(n, N)), jnp.float32)
    s = jnp.asarray(rng.normal(size=n), jnp.float32)
    return controllers.Signals(e=z, edot=z, s=s, qd_r=z, qdd_r=z, Y=Y, command=z)


def test_a_registered_law_is_built_and_stepped_by_its_equation(e_mod):
    assert "e_modification" in adaptation.MODIFICATIONS
    config = AdaptationConfig(("e_modification", "projection"))
    rng = np.random.default_rng(0)
    sig = _signals(rng)
    a0 = jnp.asarray(rng.normal(size=5), jnp.float32)
    a_hat = a0 + jnp.asarray(rng.normal(size=5), jnp.float32)
    dt = 0.01

    @jax.jit
    def step(nu):
        gains = adaptation_gains(P=0.5).replace(nu=nu)
        law = build_law(config, gains)
        return adaptation.adapt(law, law.init(a0), a_hat, sig, dt)[0]

    Y, s = (np.asarray(x, np.float64) for x in (sig.Y, sig.s))
    for nu in (0.0, 0.7, 3.0):  # one program, the gain traced
        a_dot = -0.5 * Y.T @ s - nu * np.linalg.norm(s) * (np.asarray(a_hat) - np.asarray(a0))
        want = np.asarray(a_hat, np.float64) + dt * a_dot  # inside projection's ball
        np.testing.assert_allclose(np.asarray(step(jnp.float32(nu))), want, rtol=1e-5)
    assert step._cache_size() == 1
    batched = jax.vmap(step)(jnp.asarray([0.0, 3.0], jnp.float32))
    np.testing.assert_allclose(
        np.asarray(batched[1]), np.asarray(step(jnp.float32(3.0))), rtol=1e-6
    )


def test_a_registered_law_has_its_gains_and_their_range(e_mod):
    gains = adaptation_gains(nu=0.25)
    assert gains.names()[-1] == "accel_hz" and float(gains.nu) == 0.25
    with pytest.raises(ValueError, match="e-modification nu must be finite and >= 0"):
        adaptation_gains(nu=-1.0)
    with pytest.raises(ValueError, match="e-modification nu must be finite and >= 0"):
        e_modification(-1.0)
    # the section's range is the law's declaration
    with pytest.raises(ConfigError, match="law.nu must be finite and >= 0"):
        e_mod(nu=-1.0)


def test_a_scenario_lowers_a_registered_law_from_its_section(e_mod):
    from nacjax.experiments.paper import PendulumFriction

    @dataclasses.dataclass(frozen=True)
    class WithE(PendulumFriction):
        law: e_mod = e_mod(modifications="e_modification", nu=0.4)

    cfg = with_overrides(WithE(), {"law.nu": "0.6", "law.P": "0.3"})
    assert leaves(cfg)["law.nu"] == "inputs.gains.adaptation.nu"
    assert cfg.law.config().modifications == ("e_modification",)
    g = cfg.gains(1).adaptation
    assert (g.nu, g.P) == (np.float32(0.6), np.float32(0.3))
    # a scenario whose section has no field for the gain keeps the law's default
    assert float(PendulumFriction().gains(1).adaptation.nu) == 0.0


def test_a_registered_law_runs_in_a_closed_loop(e_mod, pendulum):
    """On the pendulum with its true regressor and a wrong ``â(0)``: ``ν = 0`` is the
    gradient law's rollout exactly, and ``ν > 0`` keeps ``â`` nearer ``a0``."""
    net, params = networks.pendulum_true_regressor(0.5**2 / 12 + 0.25**2, 1.0, 0.25, 50.0)
    wrong = params.replace(a=params.a * jnp.array([1.5, 0.5, 1.0, 0.0]))
    loop = loops.LoopConfig(n_ticks=300)

    def program(modifications):
        ctrl = controllers.make_controller(
            net,
            switching="saturation",
            dt=pendulum.control_dt,
            adaptation=AdaptationConfig(modifications),
        )
        rollout = jax.jit(loops.make_rollout(pendulum, ctrl, loop))

        def run(nu):
            gains = controllers.Gains(
                pd=controllers.pd_gains(1),
                adaptive=controllers.adaptive_gains(1, lam=5.0, ks=0.05, k=0.0),
                adaptation=adaptation_gains(P=0.2, nu=nu),
            )
            ref = references.sinusoids([0.5], [0.3])
            inputs = loops.make_inputs(pendulum, ref, gains, net=wrong, q0=jnp.zeros(1))
            final, log = rollout(inputs)
            return np.asarray(final.ctrl.a_hat), np.asarray(log.e)

        return run

    a_grad, e_grad = program(())(0.0)
    e_run = program(("e_modification",))  # one program for both values of the gain
    (a_zero, e_zero), (a_leak, e_leak) = e_run(0.0), e_run(20.0)
    # ``ν = 0``: the law's term is exactly zero (the programs may round their sums apart)
    np.testing.assert_allclose(e_zero, e_grad, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(a_zero, a_grad, rtol=1e-5, atol=1e-7)
    a0 = np.asarray(wrong.a)
    assert np.all(np.isfinite(e_leak))
    assert np.linalg.norm(a_leak - a0) < 0.9 * np.linalg.norm(a_grad - a0)
