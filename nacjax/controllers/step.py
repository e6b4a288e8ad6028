"""One control step as a pure function: the importable controller API.

:func:`make_controller` builds a :class:`Controller` for any plant and network;
its ``step`` is what a real-time loop calls every tick::

    ctrl = make_controller(network, limits=limits_from_plant(plant), dt=0.01)
    state = ctrl.init(params.a, q0)
    theta_m, state, info = ctrl.step(gains, params.regressor, state, q, qd, ref)

Order inside a step: the command from the controller law, saturation to the
position and rate limits, then one Euler step of the adaptation law (``â`` used
by the next tick), only where ``adapt`` is true.

Faults never reach the plant. A non-finite measurement or reference, or a
non-finite command (e.g. from non-finite weights), makes the step hold the last
good command (clipped to the position limits) and leave ``â`` and the law's state
as they were; a non-finite ``â`` update is likewise not applied. Each is a bit of
``StepInfo.fault`` (:data:`FAULT_BITS`); the next step with good inputs computes a
command again (rate-limited from the held one).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from nacjax.adaptation import AdaptationConfig, AdaptationGains, adapt, adaptation_gains, build_law
from nacjax.controllers.base import Reference, Signals
from nacjax.controllers.neural_adaptive import (
    SWITCHING,
    AdaptiveGains,
    adaptive_command,
    adaptive_gains,
)
from nacjax.controllers.pd import PDGains, pd_command, pd_gains
from nacjax.controllers.saturation import CommandLimits, no_limits, saturate

KINDS = ("adaptive", "pd")
# StepInfo.fault bits
FAULT_MEASUREMENT, FAULT_REFERENCE, FAULT_COMMAND, FAULT_ADAPTATION = 1, 2, 4, 8
FAULT_BITS = {
    "measurement": FAULT_MEASUREMENT,
    "reference": FAULT_REFERENCE,
    "command": FAULT_COMMAND,
    "adaptation": FAULT_ADAPTATION,
}


def _all_finite(*xs):
    return jnp.all(jnp.asarray([jnp.all(jnp.isfinite(x)) for x in xs]))


def _tree_where(c, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(c, x, y), a, b)


@struct.dataclass
class Gains:
    """All controller gains of one rollout (traced; add a batch axis for a sweep)."""

    pd: PDGains
    adaptive: AdaptiveGains
    adaptation: AdaptationGains


def default_gains(n: int, **adaptive) -> Gains:
    """Paper PD gains, paper ``P = 0.05``, and adaptive gains from ``adaptive`` kwargs."""
    return Gains(
        pd=pd_gains(n), adaptive=adaptive_gains(n, **adaptive), adaptation=adaptation_gains()
    )


class ControllerState(NamedTuple):
    """``a_hat`` ``(N,)``, the adaptation law's state, and the last command ``(n,)``."""

    a_hat: jnp.ndarray
    adapt_state: Any
    last_command: jnp.ndarray


@struct.dataclass
class StepInfo:
    """What a step computed: its :class:`Signals`, the saturation flags ``(n,)``, ``â̇``
    and ``fault`` (int32, an OR of :data:`FAULT_BITS`; 0 when all was well)."""

    signals: Signals
    saturated: jnp.ndarray
    a_dot: jnp.ndarray
    fault: jnp.ndarray


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller's static parts; ``init`` and ``step`` are pure functions.

    Attributes:
      network: an object with ``regressor(params, qd1, q, qd2, qdd) -> (n, N)``.
      kind: ``'adaptive'`` (paper eq. 6-7) or ``'pd'`` (eq. 4).
      switching: ``'sign'`` (exact) or ``'saturation'`` (boundary layer).
      adaptation: which robust modifications follow the paper's law.
      limits: command limits (``None``: none).
      dt: control period, s.
    """

    network: Any
    kind: str = "adaptive"
    switching: str = "sign"
    adaptation: AdaptationConfig = AdaptationConfig()
    limits: CommandLimits | None = None
    dt: float = 0.01

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"controller kind must be one of {KINDS}, got {self.kind!r}")
        if self.switching not in SWITCHING:
            raise ValueError(f"switching must be one of {SWITCHING}, got {self.switching!r}")
        if not (self.dt > 0):
            raise ValueError(f"dt must be > 0, got {self.dt}")

    def init(self, a0, q0) -> ControllerState:
        """Start from estimate ``a0`` with the last command at the measured ``q0``."""
        a0 = jnp.asarray(a0, jnp.float32)
        law_state = build_law(self.adaptation, adaptation_gains()).init(a0)
        return ControllerState(
            a_hat=a0, adapt_state=law_state, last_command=jnp.asarray(q0, jnp.float32)
        )

    def step(
        self,
        gains: Gains,
        regressor_params,
        state: ControllerState,
        q,
        qd,
        ref: Reference,
        adapt_active=True,
    ):
        """One tick: ``(θ_m, new_state, StepInfo)``."""
        if self.kind == "pd":
            cmd, signals = pd_command(gains.pd, q, qd, ref)
        else:
            cmd, signals = adaptive_command(
                self.network,
                gains.adaptive,
                regressor_params,
                state.a_hat,
                q,
                qd,
                ref,
                self.switching,
            )
        limits = no_limits(q.shape[0]) if self.limits is None else self.limits
        meas_ok = _all_finite(q, qd)
        ref_ok = _all_finite(ref.q, ref.qd, ref.qdd)
        theta_m, saturated = saturate(limits, cmd, state.last_command)
        cmd_ok = _all_finite(theta_m)
        inputs_ok = meas_ok & ref_ok
        good = inputs_ok & cmd_ok
        hold = jnp.clip(state.last_command, limits.lower, limits.upper)
        theta_m = jnp.where(good, theta_m, hold)
        saturated = jnp.where(good, saturated, True)
        if self.kind == "adaptive":
            law = build_law(self.adaptation, gains.adaptation)
            a_new, law_new, a_dot = adapt(
                law, state.adapt_state, state.a_hat, signals, self.dt, adapt_active
            )
            a_ok = _all_finite(a_new)
            keep = good & a_ok
            a_hat = jnp.where(keep, a_new, state.a_hat)
            law_state = _tree_where(keep, law_new, state.adapt_state)
            a_dot = jnp.where(keep, a_dot, 0.0)
        else:
            a_ok = jnp.bool_(True)
            a_hat, law_state, a_dot = state.a_hat, state.adapt_state, jnp.zeros_like(state.a_hat)
        fault = (
            jnp.where(meas_ok, 0, FAULT_MEASUREMENT)
            | jnp.where(ref_ok, 0, FAULT_REFERENCE)
            | jnp.where(cmd_ok | ~inputs_ok, 0, FAULT_COMMAND)
            | jnp.where(a_ok | ~good, 0, FAULT_ADAPTATION)
        ).astype(jnp.int32)
        new_state = ControllerState(a_hat=a_hat, adapt_state=law_state, last_command=theta_m)
        info = StepInfo(signals=signals, saturated=saturated, a_dot=a_dot, fault=fault)
        return theta_m, new_state, info


def make_controller(
    network,
    kind: str = "adaptive",
    switching: str = "sign",
    adaptation: AdaptationConfig | None = None,
    limits: CommandLimits | None = None,
    dt: float | None = None,
    plant=None,
) -> Controller:
    """Build a :class:`Controller` (see the module docstring for an example).

    With ``plant``, the control period defaults to the plant's and the command is
    saturated to its joint limits and velocity limits unless ``limits`` is given
    (pass ``limits=no_limits(n)`` to switch saturation off).
    """
    if plant is not None:
        from nacjax.controllers.saturation import limits_from_plant

        limits = limits_from_plant(plant) if limits is None else limits
        dt = plant.control_dt if dt is None else dt
    return Controller(
        network=network,
        kind=kind,
        switching=switching,
        adaptation=adaptation or AdaptationConfig(),
        limits=limits,
        dt=0.01 if dt is None else dt,
    )
