"""A law as configuration: which modifications (static) and their gains (traced).

``build_law(config, gains)`` assembles ``chain(gradient_law(P), …)`` from a static
:class:`AdaptationConfig` and an :class:`AdaptationGains` pytree whose leaves may
carry a batch axis, so a sweep over ``P``, ``σ``, radius or dead-zone width runs
in one compiled program.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
from flax import struct

from nacjax.adaptation.laws import (
    AdaptationLaw,
    chain,
    check_gain_matrix,
    gradient_law,
    normalised,
    projection,
    sigma_modification,
)
from nacjax.adaptation.laws import dead_zone as dead_zone_law

MODIFICATIONS = ("normalised", "sigma", "dead_zone", "projection")


@dataclasses.dataclass(frozen=True)
class AdaptationConfig:
    """Which robust modifications follow the paper's law.

    ``modifications`` is a tuple drawn from ``MODIFICATIONS``; empty (the default)
    is the paper's law alone. They apply in the order given, except projection,
    which always comes last: it acts on the Euler step of everything before it,
    so ``â`` stays in its ball whatever the order written.
    """

    modifications: tuple[str, ...] = ()

    def __post_init__(self):
        bad = [m for m in self.modifications if m not in MODIFICATIONS]
        if bad:
            raise ValueError(
                f"unknown adaptation modification(s) {bad}; choose from {MODIFICATIONS}"
            )


@struct.dataclass
class AdaptationGains:
    """``P`` (scalar, ``(N,)`` or ``(N, N)``), ``sigma`` (1/s), ``dead_zone`` (rad/s),
    ``radius``, ``gamma`` (the normalisation's weight)."""

    P: jnp.ndarray
    sigma: jnp.ndarray
    dead_zone: jnp.ndarray
    radius: jnp.ndarray
    gamma: jnp.ndarray


def adaptation_gains(P=0.05, sigma=0.0, dead_zone=0.0, radius=1e3, gamma=1.0) -> AdaptationGains:
    """Validated adaptation gains (defaults: the paper's ``P = 0.05``)."""
    check_gain_matrix(P)
    # validate the others by building their laws once
    normalised(gamma)
    sigma_modification(sigma)
    dead_zone_law(dead_zone)
    projection(radius)
    f = jnp.float32
    return AdaptationGains(
        P=jnp.asarray(P, f),
        sigma=f(sigma),
        dead_zone=f(dead_zone),
        radius=f(radius),
        gamma=f(gamma),
    )


def build_law(config: AdaptationConfig, gains: AdaptationGains) -> AdaptationLaw:
    """``chain(gradient_law(P), *modifications)`` with the given gains, projection last."""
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
    return chain(*laws)
