"""The gains of a rollout and :func:`make_controller`, the guarded controller of a plant.

:func:`make_controller` composes the pieces a real-time loop wants::

    ctrl = make_controller(network, plant=plant)   # = fault_guard(saturated(neural_adaptive(…)))
    state = ctrl.init(params.a, q0)
    theta_m, state, info = ctrl.step(gains, params.regressor, state, q, qd, ref)

Order inside a step: the command from the controller law and one Euler step of the
adaptation law (``â`` used by the next tick, only where ``adapt`` is true), then
saturation to the position and rate limits, then the fault guard.
"""

from __future__ import annotations

from flax import struct

from nacjax.adaptation import AdaptationConfig, AdaptationGains, adaptation_gains
from nacjax.controllers.adaptive import AdaptiveGains, adaptive_gains, neural_adaptive
from nacjax.controllers.base import Controller
from nacjax.controllers.guards import CommandLimits, fault_guard, limits_from_plant, saturated
from nacjax.controllers.pd_baseline import PDGains, pd, pd_gains
from nacjax.controllers.supervisor import supervised

KINDS = ("adaptive", "pd")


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


def make_controller(
    network,
    kind: str = "adaptive",
    switching: str = "sign",
    adaptation: AdaptationConfig | None = None,
    limits: CommandLimits | None = None,
    dt: float | None = None,
    plant=None,
    form: str = "paper",
    supervisor: tuple[float, int] | None = None,
) -> Controller:
    """``fault_guard(saturated(pd(…) or neural_adaptive(…), limits))`` (``form``: where
    the adaptive controller's regressor is evaluated, ``adaptive.FORMS``); with
    ``supervisor`` ``(error_bound rad, limit_ticks)`` the adaptive controller is
    :func:`~nacjax.controllers.supervisor.supervised` inside the fault guard.

    With ``plant``, the control period defaults to the plant's and the command is
    saturated to its joint limits and velocity limits unless ``limits`` is given.
    Without either, the command is not limited (the fault guard still holds).
    """
    if kind not in KINDS:
        raise ValueError(f"controller kind must be one of {KINDS}, got {kind!r}")
    if plant is not None:
        limits = limits_from_plant(plant) if limits is None else limits
        dt = plant.control_dt if dt is None else dt
    dt = 0.01 if dt is None else dt
    if kind == "pd":
        base = pd(dt)
    else:
        base = neural_adaptive(network, adaptation, switching, dt, form)
    guarded = base if limits is None else saturated(base, limits)
    if supervisor is not None and kind != "pd":
        guarded = supervised(guarded, *supervisor)
    return fault_guard(guarded)
