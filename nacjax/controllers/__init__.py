"""Controllers: the PD baseline and the neural adaptive controller, and the wrappers
that guard them (saturation, the fault guard), each an ``(init, step)`` pair."""

from nacjax.controllers.adaptive import (
    FORMS,
    SWITCHING,
    AdaptiveGains,
    adaptive_command,
    adaptive_gains,
    neural_adaptive,
    paper_gains,
)
from nacjax.controllers.base import (
    Controller,
    ControllerState,
    Reference,
    Signals,
    StepInfo,
    as_gain,
)
from nacjax.controllers.build import KINDS, Gains, default_gains, make_controller
from nacjax.controllers.guards import (
    FAULT_BITS,
    CommandLimits,
    fault_guard,
    limits_from_plant,
    no_limits,
    saturate,
    saturated,
)
from nacjax.controllers.pd_baseline import PDGains, pd, pd_command, pd_gains
from nacjax.controllers.realtime import RealtimeStep
from nacjax.controllers.supervisor import FAULT_SUPERVISOR, supervised

__all__ = [
    "FAULT_BITS",
    "FAULT_SUPERVISOR",
    "KINDS",
    "FORMS",
    "SWITCHING",
    "AdaptiveGains",
    "CommandLimits",
    "Controller",
    "ControllerState",
    "Gains",
    "PDGains",
    "RealtimeStep",
    "Reference",
    "Signals",
    "StepInfo",
    "adaptive_command",
    "adaptive_gains",
    "as_gain",
    "default_gains",
    "fault_guard",
    "limits_from_plant",
    "make_controller",
    "neural_adaptive",
    "no_limits",
    "paper_gains",
    "pd",
    "pd_command",
    "pd_gains",
    "saturate",
    "saturated",
    "supervised",
]
