"""A law as configuration: which modifications (static) and their gains (traced).

``build_law(config, gains)`` assembles ``chain(gradient_law(P), …)`` from a static
:class:`AdaptationConfig` and an :class:`AdaptationGains` pytree whose leaves may
carry a batch axis, so a sweep over ``P``, ``σ``, radius or dead-zone width runs
in one compiled program.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.adaptation.laws import (
    AdaptationLaw,
    chain,
    check_gain_matrix,
    covariance_law,
    gradient_law,
    normalised,
    projection,
    sigma_modification,
)
from nacjax.adaptation.laws import composite as composite_law
from nacjax.adaptation.laws import dead_zone as dead_zone_law

MODIFICATIONS = ("normalised", "sigma", "dead_zone", "projection", "composite")
# the law the modifications follow: the paper's gradient law (eq. 7) or Neural-Fly's
# covariance law (laws.covariance_law)
BASES = ("gradient", "covariance")


@dataclasses.dataclass(frozen=True)
class AdaptationConfig:
    """Which robust modifications follow the paper's law.

    ``modifications`` is a tuple drawn from ``MODIFICATIONS``; empty (the default)
    is the paper's law alone. They apply in the order given, except projection,
    which always comes last: it acts on the Euler step of everything before it,
    so ``â`` stays in its ball whatever the order written.
    """

    modifications: tuple[str, ...] = ()
    base: str = "gradient"

    def __post_init__(self):
        bad = [m for m in self.modifications if m not in MODIFICATIONS]
        if bad:
            raise ValueError(
                f"unknown adaptation modification(s) {bad}; choose from {MODIFICATIONS}"
            )
        if self.base not in BASES:
            raise ValueError(f"adaptation law base must be one of {BASES}, got {self.base!r}")
        if self.base == "covariance" and "composite" in self.modifications:
            raise ValueError("the covariance law has its prediction term: drop 'composite'")

    @property
    def predicts(self) -> bool:
        """Whether the law uses the prediction error (``Signals.W``, ``Signals.y``)."""
        return self.base == "covariance" or "composite" in self.modifications


@struct.dataclass
class AdaptationGains:
    """``P`` (scalar, ``(N,)`` or ``(N, N)``; the covariance law's ``P(0)``), ``sigma``
    (1/s), ``dead_zone`` (rad/s), ``radius``, ``gamma`` (the normalisation's weight);
    the prediction error's: ``composite`` (its weight ``κ`` in the composite law),
    ``R``, ``Q``, ``forget`` (the covariance law's), ``accel_hz`` (the cut-off of the
    first-order filter on the measured acceleration and the applied command that the
    prediction takes)."""

    P: jnp.ndarray
    sigma: jnp.ndarray
    dead_zone: jnp.ndarray
    radius: jnp.ndarray
    gamma: jnp.ndarray
    composite: jnp.ndarray
    R: jnp.ndarray
    Q: jnp.ndarray
    forget: jnp.ndarray
    accel_hz: jnp.ndarray


def adaptation_gains(
    P=0.05,
    sigma=0.0,
    dead_zone=0.0,
    radius=1e3,
    gamma=1.0,
    composite=1.0,
    R=1e-4,
    Q=0.0,
    forget=0.0,
    accel_hz=10.0,
) -> AdaptationGains:
    """Validated adaptation gains (defaults: the paper's ``P = 0.05``)."""
    check_gain_matrix(P)
    # validate the others by building their laws once
    normalised(gamma)
    sigma_modification(sigma)
    dead_zone_law(dead_zone)
    projection(radius)
    composite_law(P, composite)
    covariance_law(P, R, Q, forget)
    if not (float(accel_hz) > 0):
        raise ValueError(f"accel_hz must be > 0, got {accel_hz}")
    f = np.float32
    return AdaptationGains(
        P=np.asarray(P, np.float32),
        sigma=f(sigma),
        dead_zone=f(dead_zone),
        radius=f(radius),
        gamma=f(gamma),
        composite=f(composite),
        R=f(R),
        Q=f(Q),
        forget=f(forget),
        accel_hz=f(accel_hz),
    )


def build_law(config: AdaptationConfig, gains: AdaptationGains) -> AdaptationLaw:
    """``chain(base law, *modifications)`` with the given gains, projection last (the
    base: ``gradient_law(P)``, or ``covariance_law(P, R, Q, forget)``)."""
    if config.base == "covariance":
        laws = [covariance_law(gains.P, gains.R, gains.Q, gains.forget)]
    else:
        laws = [gradient_law(gains.P)]
    mods = [m for m in config.modifications if m != "projection"]
    mods += [m for m in config.modifications if m == "projection"]
    for m in mods:
        if m == "normalised":
            laws.append(normalised(gains.gamma))
        elif m == "sigma":
            laws.append(sigma_modification(gains.sigma))
        elif m == "dead_zone":
            laws.append(dead_zone_law(gains.dead_zone))
        elif m == "projection":
            laws.append(projection(gains.radius))
        elif m == "composite":
            laws.append(composite_law(gains.P, gains.composite))
    return chain(*laws)
