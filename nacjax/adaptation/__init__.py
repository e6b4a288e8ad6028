"""Adaptation laws for the output layer, optax-style ``(init, update)`` pairs, registered
by name with their gains (:func:`register_law`)."""

from nacjax.adaptation.config import (
    AdaptationConfig,
    AdaptationGains,
    adaptation_gains,
    build_law,
)
from nacjax.adaptation.covariance import covariance_law
from nacjax.adaptation.gains import check_gain_matrix, check_gains, check_range, gain
from nacjax.adaptation.laws import (
    PAPER_P,
    AdaptationLaw,
    adapt,
    apply_gain,
    chain,
    composite,
    dead_zone,
    gradient_law,
    inverse_gain_quadratic,
    normalised,
    prediction_error,
    projection,
    sigma_modification,
    tail_gain,
)
from nacjax.adaptation.least_squares import composite_ls_law
from nacjax.adaptation.registry import PredictionGains, Registration, register_law


def __getattr__(name):
    # ``MODIFICATIONS``, ``BASES``: the names registered when asked
    from nacjax.adaptation import config

    return getattr(config, name)


__all__ = [
    "BASES",
    "MODIFICATIONS",
    "PAPER_P",
    "AdaptationConfig",
    "AdaptationGains",
    "AdaptationLaw",
    "PredictionGains",
    "Registration",
    "adapt",
    "adaptation_gains",
    "apply_gain",
    "build_law",
    "chain",
    "check_gain_matrix",
    "check_gains",
    "check_range",
    "composite",
    "composite_ls_law",
    "covariance_law",
    "dead_zone",
    "gain",
    "normalised",
    "gradient_law",
    "inverse_gain_quadratic",
    "prediction_error",
    "projection",
    "register_law",
    "sigma_modification",
    "tail_gain",
]
