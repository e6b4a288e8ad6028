"""Which scenario fields can be tuned by gradient, and where each lives in a rollout's
traced inputs.

A tunable field is a config path (``controller.lam``) tied to one leaf of
``(RolloutInputs, SlowSchedule)``: its value is read from and written into that
leaf, so a gradient with respect to the leaf is the gradient with respect to the
field. The optimiser works on ``log(value)`` (every tunable field is positive), a
flat vector ``z`` that :class:`ParamSpace` maps to and from the fields.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np

# path -> (read the leaf, write the leaf) on (RolloutInputs, SlowSchedule)
_ACCESS: dict[str, tuple[Callable, Callable]] = {}


_ROOTS = ("inputs", "schedule")


def _at(path: str, root: str, *attrs: str):
    """Register ``path`` as the leaf ``root.attrs[0].attrs[1]…`` of ``(inputs, schedule)``."""
    i = _ROOTS.index(root)

    def read(inputs, schedule):
        x = (inputs, schedule)[i]
        for a in attrs:
            x = getattr(x, a)
        return x

    def write(inputs, schedule, value):
        def put(obj, names):
            if not names:
                return value
            return obj.replace(**{names[0]: put(getattr(obj, names[0]), names[1:])})

        pair = [inputs, schedule]
        pair[i] = put(pair[i], attrs)
        return tuple(pair)

    _ACCESS[path] = (read, write)


_at("controller.lam", "inputs", "gains", "adaptive", "lam")
_at("controller.ks", "inputs", "gains", "adaptive", "ks")
_at("controller.k", "inputs", "gains", "adaptive", "k")
_at("controller.phi", "inputs", "gains", "adaptive", "phi")
_at("controller.k1", "inputs", "gains", "pd", "k1")
_at("controller.k2", "inputs", "gains", "pd", "k2")
_at("law.P", "inputs", "gains", "adaptation", "P")
_at("law.sigma", "inputs", "gains", "adaptation", "sigma")
_at("update.learning_rate", "schedule", "update", "learning_rate")
_at("update.prox", "schedule", "update", "prox")

TUNABLE = tuple(_ACCESS)

# a log-parametrised value never reaches 0: fields whose default is 0 start here
ZERO_START = 1e-4


@dataclasses.dataclass(frozen=True)
class ParamSpace:
    """The tuned fields as one vector ``z = log(values)``, bounded to ``[lower, upper]``
    (per field, in the field's units).

    Attributes:
      paths: the config paths tuned, in order.
      shapes: the shape of each field's leaf (``(n,)`` per joint, ``()`` a number).
      lower, upper: bounds of each field (positive numbers).
    """

    paths: tuple[str, ...]
    shapes: tuple[tuple[int, ...], ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @property
    def size(self) -> int:
        return int(sum(int(np.prod(s)) for s in self.shapes))

    def read(self, inputs, schedule) -> jnp.ndarray:
        """``z`` of one rollout's inputs (the log of each field's value; 0 → ``ZERO_START``)."""
        parts = [
            jnp.log(jnp.maximum(jnp.asarray(_ACCESS[p][0](inputs, schedule)), ZERO_START)).ravel()
            for p in self.paths
        ]
        return jnp.concatenate(parts)

    def _expand(self, per_field) -> np.ndarray:
        return np.concatenate(
            [np.full(int(np.prod(s)), v) for s, v in zip(self.shapes, per_field, strict=True)]
        )

    def clip(self, z):
        """``z`` within the bounds."""
        lo, hi = np.log(self._expand(self.lower)), np.log(self._expand(self.upper))
        return jnp.clip(z, lo.astype(np.float32), hi.astype(np.float32))

    def write(self, inputs, schedule, z):
        """``(inputs, schedule)`` with the fields set to ``exp(z)`` (traceable in ``z``)."""
        i = 0
        for p, s in zip(self.paths, self.shapes, strict=True):
            n = int(np.prod(s))
            inputs, schedule = _ACCESS[p][1](inputs, schedule, jnp.exp(z[i : i + n]).reshape(s))
            i += n
        return inputs, schedule

    def values(self, z) -> dict:
        """``{path: value}`` of ``z`` as JSON numbers (a list for a per-joint field)."""
        out, i = {}, 0
        z = np.asarray(z, dtype=np.float64)
        for p, s in zip(self.paths, self.shapes, strict=True):
            n = int(np.prod(s))
            v = np.exp(z[i : i + n])
            out[p] = v.tolist() if s else float(v[0])
            i += n
        return out


def param_space(paths, inputs, schedule, bounds: dict | None = None) -> ParamSpace:
    """The :class:`ParamSpace` of ``paths`` (tunable config paths) for one rollout's
    inputs. ``bounds``: ``{path: (lower, upper)}``; default a factor of 100 either side
    of the starting value."""
    bounds = bounds or {}
    shapes, lower, upper = [], [], []
    for p in paths:
        v = np.maximum(np.asarray(_ACCESS[p][0](inputs, schedule), dtype=np.float64), ZERO_START)
        shapes.append(tuple(v.shape))
        lo, hi = bounds.get(p, (float(v.min()) / 100.0, float(v.max()) * 100.0))
        if not 0 < lo < hi:
            raise ValueError(f"bounds of {p} must satisfy 0 < lower < upper, got {(lo, hi)}")
        lower.append(float(lo))
        upper.append(float(hi))
    return ParamSpace(tuple(paths), tuple(shapes), tuple(lower), tuple(upper))
