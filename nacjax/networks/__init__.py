"""Regressor networks: ``θ_m = Y(θ̇₁, θ, θ̇₂, θ̈) a``."""

from nacjax.networks.exact import EXACT, ExactModel, exact_model
from nacjax.networks.regressor import (
    ACTIVATIONS,
    InputStats,
    NetworkConfig,
    NetworkParams,
    RegressorNetwork,
    count_parameters,
)
from nacjax.networks.true_regressor import pendulum_true_regressor

__all__ = [
    "ACTIVATIONS",
    "EXACT",
    "ExactModel",
    "exact_model",
    "InputStats",
    "NetworkConfig",
    "NetworkParams",
    "RegressorNetwork",
    "count_parameters",
    "pendulum_true_regressor",
]
