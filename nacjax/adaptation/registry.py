"""Adaptation laws by name: each law's gains struct and how the law is built from it.

A law is registered once, with :func:`register_law`::

    @struct.dataclass
    class LeakGains:
        beta: jnp.ndarray = gain(0.1, what="leak beta")

    def leak(beta) -> AdaptationLaw: ...

    register_law("leak", LeakGains, lambda g: leak(g.beta))

and is then a modification of :class:`~nacjax.adaptation.config.AdaptationConfig`
(or, with ``base=True``, a base law) that :func:`~nacjax.adaptation.config.build_law`
builds from a rollout's :class:`AdaptationGains`: the traced gains of every registered
law, one leaf per gain name (a gain shared by laws, the gain ``P``, is one leaf), in the
order the laws were registered, then the prediction filter's (:class:`PredictionGains`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from nacjax.adaptation.gains import check_gains, declared, gain


@struct.dataclass
class PredictionGains:
    """What a law that learns from its prediction error needs of the controller:
    ``accel_hz``, the cut-off of the first-order filter on the measured acceleration
    and the applied command that the prediction takes."""

    accel_hz: jnp.ndarray = gain(10.0, positive=True, what="accel_hz")


@dataclasses.dataclass(frozen=True)
class Registration:
    """A law: ``gains`` (its gains struct, fields made by
    :func:`~nacjax.adaptation.gains.gain`), ``build(gains) -> AdaptationLaw``; ``base``:
    the first link of a chain (else a modification after it); ``predicts``: it uses the
    prediction error (``Signals.W``, ``Signals.y``); ``last``: applied after every other
    modification (projection acts on the Euler step of the rest)."""

    name: str
    gains: type
    build: Callable
    base: bool = False
    predicts: bool = False
    last: bool = False


LAWS: dict[str, Registration] = {}


def register_law(
    name: str,
    gains_type: type,
    build: Callable,
    *,
    base: bool = False,
    predicts: bool = False,
    last: bool = False,
) -> Registration:
    """Make law ``name`` known to :func:`~nacjax.adaptation.config.build_law`. A gain
    name another law declares too must have the same default and range there."""
    if name in LAWS:
        raise ValueError(f"adaptation law {name!r} is registered already")
    known = gain_fields()
    for gname, f in declared(gains_type).items():
        if gname in known and (known[gname].default, known[gname].metadata) != (
            f.default,
            f.metadata,
        ):
            raise ValueError(f"law {name!r} declares gain {gname!r} unlike another law")
    reg = Registration(name, gains_type, build, base, predicts, last)
    LAWS[name] = reg
    return reg


def law(name: str) -> Registration:
    return LAWS[name]


def bases() -> tuple[str, ...]:
    """The registered base laws, in registration order."""
    return tuple(n for n, r in LAWS.items() if r.base)


def modifications() -> tuple[str, ...]:
    """The registered modifications, in registration order."""
    return tuple(n for n, r in LAWS.items() if not r.base)


def ordered(names) -> list[str]:
    """Modifications ``names`` in the order they apply: as given, those registered
    ``last`` (projection) after the rest."""
    names = list(names)
    return [m for m in names if not LAWS[m].last] + [m for m in names if LAWS[m].last]


def gain_fields() -> dict[str, dataclasses.Field]:
    """``{name: field}`` of every registered law's gains, then the prediction filter's."""
    out: dict = {}
    for reg in LAWS.values():
        for name, f in declared(reg.gains).items():
            out.setdefault(name, f)
    for name, f in declared(PredictionGains).items():
        out.setdefault(name, f)
    return out


def default_gain(name: str):
    """The declared default of gain ``name`` (a registered law's or the prediction's)."""
    return gain_fields()[name].default


@jax.tree_util.register_pytree_with_keys_class
class AdaptationGains:
    """The traced gains of every registered law, as attributes (``gains.P``,
    ``gains.sigma``, …; :func:`gain_fields`), a pytree of one leaf each (a leading axis
    for a batch). Made by :func:`~nacjax.adaptation.config.adaptation_gains`."""

    __slots__ = ("_values",)

    def __init__(self, **values):
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            return self._values[name]
        except KeyError:
            raise AttributeError(f"no adaptation gain {name!r}") from None

    def __setattr__(self, name, value):
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __reduce__(self):
        return (_rebuild, (tuple(self._values.items()),))

    def __repr__(self):
        return f"AdaptationGains({', '.join(f'{k}={v!r}' for k, v in self._values.items())})"

    def names(self) -> tuple[str, ...]:
        return tuple(self._values)

    def replace(self, **values) -> AdaptationGains:
        unknown = sorted(set(values) - set(self._values))
        if unknown:
            raise ValueError(f"unknown adaptation gain(s) {unknown}")
        return AdaptationGains(**{**self._values, **values})

    def tree_flatten_with_keys(self):
        keys = tuple(self._values)
        return tuple((jax.tree_util.GetAttrKey(k), self._values[k]) for k in keys), keys

    @classmethod
    def tree_unflatten(cls, keys, children):
        return cls(**dict(zip(keys, children, strict=True)))


def _rebuild(items) -> AdaptationGains:
    return AdaptationGains(**dict(items))


def gains_of(reg: Registration, gains: AdaptationGains):
    """Law ``reg``'s own gains struct, its fields read from ``gains``."""
    return reg.gains(**{name: getattr(gains, name) for name in declared(reg.gains)})


def check_law_gains(values: dict) -> None:
    """Check ``values`` (gain name -> value, concrete) as each registered law and the
    prediction filter declare them."""
    for gains_type in [r.gains for r in LAWS.values()] + [PredictionGains]:
        names = declared(gains_type)
        check_gains(gains_type(**{n: values[n] for n in names if n in values}))
