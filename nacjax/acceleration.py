"""Joint acceleration from sampled velocities (non-causal, as in the paper).

The paper approximates ``θ̈`` by cubic-spline interpolation of ``θ̇``. Offline data
(:mod:`nacjax.training`) uses a ``scipy.interpolate.CubicSpline`` through the samples
(not-a-knot ends, float64), differentiated at the sample times; a central finite
difference is offered for comparison. Both act along axis ``-2`` of ``(…, T, n)``
arrays. Inside the jitted slow loop, :func:`spline_acceleration_jax` is the natural
cubic spline of a (partly filled) buffer, a tridiagonal solve in JAX.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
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


END_CONDITIONS = ("natural", "not-a-knot")


def spline_acceleration_jax(qd, dt: float, n_valid=None, end: str = "natural"):
    """Derivative at the knots of the cubic spline through ``qd`` ``(T, n)``, in JAX.

    The knot slopes ``m`` of a cubic spline with spacing ``h`` solve
    ``m_{i-1} + 4 m_i + m_{i+1} = 3 (y_{i+1} − y_{i-1}) / h`` inside; at the ends
    ``2 m_0 + m_1 = 3 (y_1 − y_0) / h`` (natural: zero curvature) or
    ``m_0 + 2 m_1 = (−5 y_0 + 4 y_1 + y_2) / (2h)`` (not-a-knot: one cubic over the
    first two intervals, scipy's ``CubicSpline`` default), mirrored at the last knot.
    One tridiagonal solve either way.

    Args:
      qd: ``(T, n)`` samples.
      dt: their spacing, s.
      n_valid: (traced int) only the first ``n_valid`` rows are data: the spline
        runs through them alone, with its end at row ``n_valid − 1``, and the rows
        after it are 0. ``None``: all ``T`` rows.
      end: ``"natural"`` (the slow loop's buffer) or ``"not-a-knot"``.
    """
    if end not in END_CONDITIONS:
        raise ValueError(f"spline end condition must be one of {END_CONDITIONS}, got {end!r}")
    T = qd.shape[0]
    last = jnp.int32(T - 1) if n_valid is None else jnp.asarray(n_valid, jnp.int32) - 1
    i = jnp.arange(T)
    y_prev = jnp.concatenate([qd[:1], qd[:-1]])
    y_next = jnp.concatenate([qd[1:], qd[-1:]])
    col = lambda c: c[:, None]  # noqa: E731
    ends = (i == 0) | (i == last)
    if end == "natural":
        first_rhs, last_rhs = 3 * (y_next - qd) / dt, 3 * (qd - y_prev) / dt
        d_end, off_end = 2.0, 1.0
    else:
        y_prev2 = jnp.concatenate([qd[:2], qd[:-2]])
        y_next2 = jnp.concatenate([qd[2:], qd[-2:]])
        first_rhs = (-5 * qd + 4 * y_next + y_next2) / (2 * dt)
        last_rhs = (-y_prev2 - 4 * y_prev + 5 * qd) / (2 * dt)
        d_end, off_end = 1.0, 2.0
    rhs = jnp.where(
        col(i == 0),
        first_rhs,
        jnp.where(col(i == last), last_rhs, 3 * (y_next - y_prev) / dt),
    )
    rhs = jnp.where(col(i <= last), rhs, 0.0)
    d = jnp.where(i > last, 1.0, jnp.where(ends, d_end, 4.0))
    dl = jnp.where((i == 0) | (i > last), 0.0, jnp.where(i == last, off_end, 1.0))
    du = jnp.where(i >= last, 0.0, jnp.where(i == 0, off_end, 1.0))
    return jax.lax.linalg.tridiagonal_solve(dl, d, du, rhs)
