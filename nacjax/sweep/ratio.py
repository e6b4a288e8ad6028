"""The update-rate ratio study inside a sweep: the swept update period
(``slow_period_s``; the ratio is its length in control ticks), the first update that
follows it, the best period per payload and the error-against-ratio figure."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

RATIO_FIELD = "slow_period_s"


def first_update_follows_period(cfg, point: dict):
    """Where the update period is swept and the first update time is not, the first
    update comes one period after collection starts, as in the paper's schedule."""
    if RATIO_FIELD in point and "first_update_s" not in point:
        return dataclasses.replace(cfg, first_update_s=cfg.collect_on_s + cfg.slow_period_s)
    return cfg


def _mean_last(table, by: str, key: str = RATIO_FIELD):
    """``{by value: {ratio value: (mean last-window error, diverged count)}}`` over the other axes."""
    acc: dict = {}
    for t in table:
        d = acc.setdefault(t[by], {}).setdefault(t[key], [])
        d.append(math.inf if t["diverged"] else t["frobenius"][-1])
    return acc


def _best_per(table, by: str):
    out = {}
    for v, per in _mean_last(table, by).items():
        means = {k: float(np.mean(x)) for k, x in per.items()}
        kbest = min(means, key=means.get)
        out[str(v)] = {RATIO_FIELD: kbest, "mean_last_window_frobenius": means[kbest]}
    return out
