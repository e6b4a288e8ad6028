"""Controllers: PD baseline and neural adaptive, as pure functions."""

from nacjax.controllers.base import Reference, Signals, as_gain
from nacjax.controllers.neural_adaptive import (
    SWITCHING,
    AdaptiveGains,
    adaptive_command,
    adaptive_gains,
    paper_gains,
)
from nacjax.controllers.pd import PDGains, pd_command, pd_gains
from nacjax.controllers.saturation import CommandLimits, limits_from_plant, no_limits, saturate
from nacjax.controllers.step import (
    FAULT_BITS,
    Controller,
    ControllerState,
    Gains,
    StepInfo,
    default_gains,
    make_controller,
)

__all__ = [
    "FAULT_BITS",
    "SWITCHING",
    "AdaptiveGains",
    "CommandLimits",
    "Controller",
    "ControllerState",
    "Gains",
    "PDGains",
    "Reference",
    "Signals",
    "StepInfo",
    "adaptive_command",
    "adaptive_gains",
    "as_gain",
    "default_gains",
    "limits_from_plant",
    "make_controller",
    "no_limits",
    "paper_gains",
    "pd_command",
    "pd_gains",
    "saturate",
]
