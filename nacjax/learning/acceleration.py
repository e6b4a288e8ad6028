"""Joint acceleration from sampled velocities (non-causal, as in the paper).

The paper approximates ``θ̈`` by cubic-spline interpolation of ``θ̇``: here a
``scipy.interpolate.CubicSpline`` through the samples (not-a-knot ends),
differentiated at the sample times. A central finite difference is offered for
comparison. Both act along axis ``-2`` of ``(…, T, n)`` arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

METHODS = ("spline", "finite_difference")


def spline_acceleration(qd, dt: float) -> np.ndarray:
    """``θ̈`` at the sample times from a cubic spline through ``θ̇`` ``(…, T, n)``."""
    qd = np.asarray(qd, dtype=np.float64)
    if qd.shape[-2] < 4:
        raise ValueError(f"spline acceleration needs at least 4 samples, got {qd.shape[-2]}")
    t = np.arange(qd.shape[-2]) * dt
    return CubicSpline(t, qd, axis=-2).derivative()(t)


def finite_difference_acceleration(qd, dt: float) -> np.ndarray:
    """``θ̈`` by central differences (one-sided at the ends), ``(…, T, n)``."""
    return np.gradient(np.asarray(qd, dtype=np.float64), dt, axis=-2)


def acceleration(qd, dt: float, method: str = "spline") -> np.ndarray:
    if method == "spline":
        return spline_acceleration(qd, dt)
    if method == "finite_difference":
        return finite_difference_acceleration(qd, dt)
    raise ValueError(f"acceleration method must be one of {METHODS}, got {method!r}")
