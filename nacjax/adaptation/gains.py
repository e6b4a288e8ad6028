"""A law's gains as a small struct of declared fields, and the one range check.

Each law declares its gains as a :func:`flax.struct.dataclass` whose fields are made
by :func:`gain`: the default and the range (``> 0`` or ``>= 0``, or a gain matrix).
:func:`check_gains` checks a struct's concrete values against those declarations
(traced values pass: they were checked where they were made), so the law's factory,
the validated gains of a rollout and a scenario's section all read one declaration.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from flax import struct


def gain(default, *, positive: bool = False, what: str | None = None, matrix: bool = False):
    """A gain field with ``default``: ``> 0`` where ``positive``, else ``>= 0``; ``what``
    names it in messages (default: the field's name); ``matrix``: a gain matrix (a
    scalar, a positive diagonal or a symmetric positive-definite matrix,
    :func:`check_gain_matrix`)."""
    meta = {"gain": True, "positive": positive or matrix, "what": what, "matrix": matrix}
    return struct.field(pytree_node=True, default=default, metadata=meta)


def concrete(x):
    """``x`` as a float64 array, or ``None`` for a tracer."""
    try:
        return np.asarray(x, dtype=np.float64)
    except Exception:  # a tracer
        return None


def check_range(what: str, value, positive: bool = False) -> None:
    """Reject a concrete ``value`` that is not finite, or not ``> 0`` (``positive``) or
    ``>= 0`` everywhere."""
    v = concrete(value)
    if v is None:
        return
    if not np.all(np.isfinite(v)) or np.any(v <= 0 if positive else v < 0):
        rel = "> 0" if positive else ">= 0"
        raise ValueError(f"{what} must be finite and {rel}, got {v.tolist()}")


def check_gain_matrix(P, n_features: int | None = None) -> None:
    """Reject a non-positive scalar, a non-symmetric or non-positive-definite matrix."""
    p = concrete(P)
    if p is None:
        return
    if not np.all(np.isfinite(p)):
        raise ValueError(f"adaptation gain P must be finite, got {p}")
    if p.ndim == 0:
        if p <= 0:
            raise ValueError(f"adaptation gain P must be > 0, got {float(p)}")
        return
    if p.ndim == 1:
        if np.any(p <= 0):
            raise ValueError("adaptation gain P (diagonal) must be > 0 everywhere")
        shape_ok = n_features is None or p.shape == (n_features,)
    elif p.ndim == 2:
        if p.shape[0] != p.shape[1] or not np.allclose(
            p, p.T, atol=1e-8 * max(1.0, np.abs(p).max())
        ):
            raise ValueError(f"adaptation gain P must be a symmetric matrix, got shape {p.shape}")
        if np.linalg.eigvalsh(p).min() <= 0:
            raise ValueError(
                "adaptation gain P must be positive definite (smallest eigenvalue <= 0)"
            )
        shape_ok = n_features is None or p.shape == (n_features, n_features)
    else:
        raise ValueError(
            f"adaptation gain P must be a scalar, a vector or a matrix, got ndim {p.ndim}"
        )
    if not shape_ok:
        raise ValueError(f"adaptation gain P has shape {p.shape}, the network has N = {n_features}")


def declared(gains_type) -> dict[str, dataclasses.Field]:
    """``{name: field}`` of the gain fields of a gains struct (class or instance)."""
    return {f.name: f for f in dataclasses.fields(gains_type) if f.metadata.get("gain")}


def check_gains(gains):
    """``gains`` (a gains struct) with every concrete value checked against its field's
    declaration; returns it."""
    for name, f in declared(gains).items():
        value = getattr(gains, name)
        if f.metadata["matrix"]:
            check_gain_matrix(value)
        else:
            check_range(f.metadata["what"] or name, value, f.metadata["positive"])
    return gains


def as_leaf(field: dataclasses.Field, value):
    """A gain's value as the float32 leaf a rollout's inputs hold (an array for a gain
    matrix, a NumPy scalar otherwise)."""
    if field.metadata.get("matrix") or np.ndim(value):
        return np.asarray(value, np.float32)
    return np.float32(value)
