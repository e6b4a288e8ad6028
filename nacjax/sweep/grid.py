"""The grid of a sweep: fields (by path, ``schedule.slow_period_s``, or by name where
that is unambiguous, ``slow_period_s``) and their values, one config per point."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import resolve, with_overrides
from nacjax.scenario.registry import registered
from nacjax.sweep.ratio import first_update_follows_period


class SweepError(ValueError):
    """Bad grid, or an output directory that holds another sweep."""


def load_grid(grid, scenario: str) -> dict[str, list]:
    """A grid from a JSON path or dict, checked against the scenario's fields."""
    scenarios = registered()
    if scenario not in scenarios:
        raise SweepError(f"unknown scenario {scenario!r}; choose from {', '.join(scenarios)}")
    cls = scenarios[scenario].config
    if not cls.slow_loop:
        raise SweepError(
            f"{scenario} has no online learning to sweep; use baxter-exp2 or pendulum-friction"
        )
    if not isinstance(grid, dict):
        try:
            grid = json.loads(Path(grid).read_text())
        except FileNotFoundError:
            raise SweepError(f"grid file {grid} not found") from None
        except json.JSONDecodeError as err:
            raise SweepError(f"grid file {grid} is not valid JSON: {err}") from None
    if not isinstance(grid, dict) or not grid:
        raise SweepError("the grid must be a JSON object mapping field names to lists")
    out = {}
    for k, v in grid.items():
        try:
            resolve(cls(), k)
        except ConfigError as err:
            raise SweepError(f"grid field {k!r} is not a field of {scenario}: {err}") from None
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise SweepError(f"grid field {k!r} has no values")
        out[k] = vals
    return out


def grid_points(grid: dict[str, list]) -> list[dict]:
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]


def point_config(base, point: dict):
    """The config of one grid point. When the update period varies and the first
    update time is not itself swept, the first update follows the period
    (``collect_on_s + slow_period_s``), as in the paper's schedule."""
    return first_update_follows_period(with_overrides(base, point), point)
