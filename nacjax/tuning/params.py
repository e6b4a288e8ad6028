"""Which scenario fields can be tuned by gradient, and where each lives in a rollout's
traced inputs.

A tunable field is a config path (``controller.lam``) declared with
``traced(..., at=LEAF, tune=True)`` in its section, ``LEAF`` one leaf of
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

from nacjax.scenario.fields import leaves, per_joint_field, tunable
from nacjax.scenario.scenario import Scenario

_ROOTS = ("inputs", "schedule")


def _access(leaf: str) -> tuple[Callable, Callable]:
    """``(read, write)`` of the leaf ``'inputs.gains.adaptive.lam'`` of ``(inputs, schedule)``."""
    root, *attrs = leaf.split(".")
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

    return read, write


# the fields declared tunable (``traced(..., tune=True)`` in the sections), and where
# each lives: path -> (read the leaf, write the leaf) on (RolloutInputs, SlowSchedule)
_LEAVES = leaves(Scenario)
TUNABLE = tunable(Scenario)
_ACCESS: dict[str, tuple[Callable, Callable]] = {p: _access(_LEAVES[p]) for p in TUNABLE}
# fields the config holds as one number (``controller.k``) at a leaf of one per joint:
# tuned as one number, so the value tuning reports is one the config can take
_ONE_VALUE = frozenset(p for p in TUNABLE if not per_joint_field(Scenario, p))

# a log-parametrised value never reaches 0: fields whose default is 0 start here
ZERO_START = 1e-4


def _read(path, inputs, schedule):
    """The value of ``path`` in one rollout's inputs, shaped as the config holds it."""
    leaf = jnp.asarray(_ACCESS[path][0](inputs, schedule))
    return leaf.reshape(-1)[0] if path in _ONE_VALUE and leaf.ndim else leaf


@dataclasses.dataclass(frozen=True)
class ParamSpace:
    """The tuned fields as one vector ``z = log(values)``, bounded to ``[lower, upper]``
    (per field, in the field's units).

    Attributes:
      paths: the config paths tuned, in order.
      shapes: the shape of each field in ``z`` (``(n,)`` per joint, ``()`` a number; a
        field the config holds as one number is one number here, whatever its leaf).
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
            jnp.log(jnp.maximum(_read(p, inputs, schedule), ZERO_START)).ravel() for p in self.paths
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
            value = jnp.exp(z[i : i + n]).reshape(s)
            if p in _ONE_VALUE:
                value = jnp.broadcast_to(value, jnp.shape(_ACCESS[p][0](inputs, schedule)))
            inputs, schedule = _ACCESS[p][1](inputs, schedule, value)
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
        v = np.maximum(np.asarray(_read(p, inputs, schedule), dtype=np.float64), ZERO_START)
        shapes.append(tuple(v.shape))
        lo, hi = bounds.get(p, (float(v.min()) / 100.0, float(v.max()) * 100.0))
        if not 0 < lo < hi:
            raise ValueError(f"bounds of {p} must satisfy 0 < lower < upper, got {(lo, hi)}")
        lower.append(float(lo))
        upper.append(float(hi))
    return ParamSpace(tuple(paths), tuple(shapes), tuple(lower), tuple(upper))
