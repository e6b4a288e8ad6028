"""Each method's tuning budget: its rate (an ILC method's learning gain) on a grid of
:data:`GRID_POINTS` log-spaced values around its default, chosen on training references
by :func:`choose_rate`; where every value diverges on a training run, the grid moves
down (:func:`shifted`)."""

from __future__ import annotations

import math

import numpy as np

from nacjax.scenario.fields import get

GRID_POINTS = 5  # the tuning budget: values of each method's rate
GRID_SPAN = 100.0  # the grid spans default / sqrt(span) … default · sqrt(span), log-spaced
# where every value diverges on a training run, the grid moves down by GRID_SPAN (a
# smaller adaptation gain), at most this many times
GRID_SHIFTS = 2


def grid(base: float) -> list[float]:
    """:data:`GRID_POINTS` values spanning ×:data:`GRID_SPAN` around ``base``, the middle."""
    k = np.arange(GRID_POINTS) - (GRID_POINTS - 1) / 2
    return [float(base * GRID_SPAN ** (x / (GRID_POINTS - 1))) for x in k]


def method_grid(config, method) -> list[float]:
    """``method``'s grid on ``config``: around its default (an ILC method's gain), else
    around its rate's value on the scenario; ``[nan]`` where it has nothing to tune."""
    if method.ilc is None and method.rate is None:
        return [math.nan]
    base = method.default if method.default is not None else float(get(config, method.rate))
    return grid(base)


def shifted(values: list[float]) -> list[float]:
    """The grid moved down by its span (every value diverged somewhere)."""
    return [v / GRID_SPAN for v in values]


def _median(xs):
    xs = [x for x in xs if np.isfinite(x)]
    return float(np.median(xs)) if xs else math.nan


def choose_rate(values: list, runs: dict) -> tuple:
    """``(chosen, scores, diverged)``: the value of ``values`` with the lowest median
    error over its training runs (``runs[v]``: ``(error, diverged)`` pairs) among those
    with no diverged run (a value that diverges on some runs would otherwise win on the
    median of the rest); the middle value where none is eligible. ``scores[v]``: the
    median over the runs that did not diverge; ``diverged[v]``: how many did."""
    scores = {v: _median([e for e, gone in runs[v] if not gone]) for v in values}
    diverged = {v: sum(gone for _, gone in runs[v]) for v in values}
    eligible = {v: x for v, x in scores.items() if not diverged[v] and np.isfinite(x)}
    chosen = min(eligible, key=eligible.get) if eligible else values[len(values) // 2]
    return chosen, scores, diverged
