"""Gradients through the closed loop: gains fitted to a plant (``nacjax tune``).

* :mod:`~nacjax.tuning.params`: the tunable fields and where each lives in a
  rollout's traced inputs (:class:`ParamSpace`, ``z = log(values)``).
* :mod:`~nacjax.tuning.loss`: the closed-loop loss as a pure function of ``z`` and
  its gradient by forward or reverse mode.
* :mod:`~nacjax.tuning.tune`: the optimisation, its checks and files.
"""

from nacjax.tuning.loss import (
    Health,
    closed_loop_errors,
    closed_loop_loss,
    differentiable,
    value_and_grad,
)
from nacjax.tuning.params import TUNABLE, ParamSpace, param_space
from nacjax.tuning.tune import TuneConfig, TuneError, gradient_check, trajectories, tune

__all__ = [
    "TUNABLE",
    "Health",
    "ParamSpace",
    "TuneConfig",
    "TuneError",
    "closed_loop_errors",
    "differentiable",
    "closed_loop_loss",
    "gradient_check",
    "param_space",
    "trajectories",
    "tune",
    "value_and_grad",
]
