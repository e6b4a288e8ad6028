"""Plant parameters from a robot's log (``nacjax identify``).

* :mod:`~nacjax.identification.log`: the log (``t``, ``theta_m``, ``q``, ``qd``), its
  checks, and logs recorded from a simulated plant.
* :mod:`~nacjax.identification.params`: the identifiable parameters and where each
  lives in a plant and its variation.
* :mod:`~nacjax.identification.fit`: the segment residuals, their Jacobian and the
  Levenberg–Marquardt step, as pure functions.
* :mod:`~nacjax.identification.command`: the whole fit on a log, with its output folder.
"""

from nacjax.identification.command import identify, plant_for_log
from nacjax.identification.fit import (
    IdentifyConfig,
    LMState,
    Problem,
    Segments,
    evaluate,
    jacobian,
    lm_init,
    lm_step,
    loss,
    problem,
    residuals,
    segments,
    simulate,
)
from nacjax.identification.log import LogError, PlantLog, check_log, load_log, record_log
from nacjax.identification.params import PARAMS, apply, as_json, from_json, read

__all__ = [
    "PARAMS",
    "IdentifyConfig",
    "LMState",
    "LogError",
    "PlantLog",
    "Problem",
    "Segments",
    "apply",
    "as_json",
    "check_log",
    "evaluate",
    "from_json",
    "identify",
    "jacobian",
    "lm_init",
    "lm_step",
    "load_log",
    "loss",
    "plant_for_log",
    "problem",
    "read",
    "record_log",
    "residuals",
    "segments",
    "simulate",
]
