"""Tracking-error metrics: per joint ℓ₂ / ℓ∞, Frobenius norm per time window (from a
per-tick log or from the block sums of a block log)."""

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


def block_window_frobenius(e_sq, block_s: float, windows) -> list[float]:
    """Frobenius norm per ``(start, end]`` window from per-block sums of ``e²``.

    ``e_sq (blocks, n)``: the block log's sums (block ``b`` ends at ``(b + 1) block_s``);
    window edges must be multiples of ``block_s``.
    """
    e_sq = np.asarray(e_sq, dtype=np.float64)
    t_end = (np.arange(e_sq.shape[0]) + 1) * block_s
    return [
        float(np.sqrt(np.sum(e_sq[(t_end > a + 1e-9) & (t_end <= b + 1e-9)]))) for a, b in windows
    ]


def at_window_ends(series, block_s: float, windows) -> list[float]:
    """The value of a per-block ``series`` at the last block of each window."""
    series = np.asarray(series)
    t_end = (np.arange(series.shape[0]) + 1) * block_s
    return [float(series[max(0, int(np.searchsorted(t_end, b - 1e-9)))]) for _, b in windows]
