"""Tracking-error metrics: per joint ℓ₂ / ℓ∞, Frobenius norm per time window."""

from __future__ import annotations

import numpy as np


def per_joint_norms(e) -> dict[str, list[float]]:
    """ℓ₂ and ℓ∞ over time of each joint's error ``e (T, n)`` (samples at each tick)."""
    e = np.asarray(e, dtype=np.float64)
    return {
        "l2": np.sqrt(np.sum(e**2, axis=0)).tolist(),
        "linf": np.max(np.abs(e), axis=0).tolist(),
    }


def window_frobenius(t, e, windows) -> list[float]:
    """Frobenius norm of ``e (T, n)`` over each ``[start, end)`` window of ``t``."""
    t, e = np.asarray(t), np.asarray(e, dtype=np.float64)
    out = []
    for start, end in windows:
        sel = (t >= start) & (t < end)
        out.append(float(np.sqrt(np.sum(e[sel] ** 2))))
    return out
