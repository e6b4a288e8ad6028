"""Iterative learning control: the update laws (:mod:`nacjax.ilc.laws`) and the trials
that repeat a reference and learn over them (:mod:`nacjax.ilc.trials`)."""

from nacjax.ilc.laws import (
    Learned,
    adjoint,
    gradient_step,
    normalised_gradient_step,
    p_type_update,
    reversed_probe,
    zero_phase_lowpass,
)
from nacjax.ilc.trials import UPDATES, TrialResult, TrialSettings, Update, run_trials, update

__all__ = [
    "UPDATES",
    "Learned",
    "TrialResult",
    "TrialSettings",
    "Update",
    "adjoint",
    "gradient_step",
    "normalised_gradient_step",
    "p_type_update",
    "reversed_probe",
    "run_trials",
    "update",
    "zero_phase_lowpass",
]
