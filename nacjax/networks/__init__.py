"""Regressor networks: ``θ_m = Y(θ̇₁, θ, θ̇₂, θ̈) a``."""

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
    "InputStats",
    "NetworkConfig",
    "NetworkParams",
    "RegressorNetwork",
    "count_parameters",
    "pendulum_true_regressor",
]
