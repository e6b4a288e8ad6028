"""The update-rate ratio study inside a sweep: the swept update period
(``schedule.slow_period_s``; the ratio is its length in control ticks), the first
update that follows it, the best period per payload and the error-against-ratio figure.

A grid names a field as the user wrote it (``slow_period_s`` or its path); the
study finds its axes by the paths they resolve to."""

from __future__ import annotations

import math

import numpy as np

from nacjax.scenario.fields import resolve, with_overrides

RATIO_PATH = "schedule.slow_period_s"
PAYLOAD_PATH = "plant.payload_kg"


def grid_key(base, names, path: str) -> str | None:
    """The name among ``names`` (grid keys) that stands for field ``path``, if any."""
    return next((k for k in names if resolve(base, k) == path), None)


def first_update_follows_period(cfg, point: dict):
    """Where the update period is swept and the first update time is not, the first
    update comes one period after collection starts, as in the paper's schedule."""
    swept = {resolve(cfg, k) for k in point}
    if RATIO_PATH in swept and "schedule.first_update_s" not in swept:
        s = cfg.schedule
        return with_overrides(cfg, {"schedule.first_update_s": s.collect_on_s + s.slow_period_s})
    return cfg


def _mean_last(table, by: str, key: str):
    """``{by value: {ratio value: (mean last-window error, diverged count)}}`` over the other axes."""
    acc: dict = {}
    for t in table:
        d = acc.setdefault(t[by], {}).setdefault(t[key], [])
        d.append(math.inf if t["diverged"] else t["frobenius"][-1])
    return acc


def best_per(table, by: str, key: str):
    out = {}
    for v, per in _mean_last(table, by, key).items():
        means = {k: float(np.mean(x)) for k, x in per.items()}
        kbest = min(means, key=means.get)
        out[str(v)] = {key: kbest, "mean_last_window_frobenius": means[kbest]}
    return out
