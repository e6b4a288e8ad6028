"""Regressor networks: ``θ_m = Y(θ̇₁, θ, θ̇₂, θ̈) a`` (plus a known part, for a network
that has one: ``known(params, θ̇₁, θ, θ̇₂, θ̈)``, :mod:`nacjax.networks.rigid_body`)."""

from nacjax.networks.exact import EXACT, NOMINAL, ExactModel, exact_model, nominal_model
from nacjax.networks.regressor import (
    ACTIVATIONS,
    InputStats,
    NetworkConfig,
    NetworkParams,
    RegressorNetwork,
    count_parameters,
)
from nacjax.networks.rigid_body import (
    RIGID_BODIES,
    RIGID_BODY,
    RIGID_BODY_FRICTION,
    RIGID_BODY_PLUS,
    RigidBodyRegressor,
    rigid_body_model,
)
from nacjax.networks.true_regressor import pendulum_true_regressor

__all__ = [
    "ACTIVATIONS",
    "EXACT",
    "NOMINAL",
    "RIGID_BODIES",
    "RIGID_BODY",
    "RIGID_BODY_FRICTION",
    "RIGID_BODY_PLUS",
    "RigidBodyRegressor",
    "ExactModel",
    "exact_model",
    "nominal_model",
    "InputStats",
    "NetworkConfig",
    "NetworkParams",
    "RegressorNetwork",
    "count_parameters",
    "pendulum_true_regressor",
    "rigid_body_model",
]
