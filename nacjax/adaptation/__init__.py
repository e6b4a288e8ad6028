"""Adaptation laws for the output layer, optax-style ``(init, update)`` pairs."""

from nacjax.adaptation.config import (
    BASES,
    MODIFICATIONS,
    AdaptationConfig,
    AdaptationGains,
    adaptation_gains,
    build_law,
)
from nacjax.adaptation.laws import (
    AdaptationLaw,
    adapt,
    apply_gain,
    chain,
    check_gain_matrix,
    composite,
    covariance_law,
    dead_zone,
    gradient_law,
    inverse_gain_quadratic,
    normalised,
    prediction_error,
    projection,
    sigma_modification,
)

__all__ = [
    "BASES",
    "MODIFICATIONS",
    "AdaptationConfig",
    "AdaptationGains",
    "AdaptationLaw",
    "adapt",
    "adaptation_gains",
    "apply_gain",
    "build_law",
    "chain",
    "check_gain_matrix",
    "composite",
    "covariance_law",
    "dead_zone",
    "normalised",
    "gradient_law",
    "inverse_gain_quadratic",
    "prediction_error",
    "projection",
    "sigma_modification",
]
