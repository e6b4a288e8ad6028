"""``pendulum-friction``: systems I and II on the pendulum through a change of friction
(the paper's Simulation). Measured by :func:`~nacjax.experiments.two_systems.run_two_systems`,
reported by :func:`nacjax.experiments.report.pendulum_report`."""

from __future__ import annotations

from pathlib import Path

from nacjax.experiments import report
from nacjax.experiments.two_systems import (
    run_two_systems,
    two_systems_diverged,
    two_systems_warnings,
)
from nacjax.scenario.results import ProtocolResult


def pendulum_friction(config, out: Path) -> ProtocolResult:
    """The protocol: measure, warn, report (``table.md``'s lines, ``metrics.json``,
    ``tracking_error.png``)."""
    result = run_two_systems(config)
    metrics, lines = report.pendulum_report(config, result, out)
    warnings = tuple(two_systems_warnings(result))
    return ProtocolResult(metrics, lines, warnings, two_systems_diverged(result))
