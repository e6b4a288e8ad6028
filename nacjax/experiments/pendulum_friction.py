"""``pendulum-friction``: systems I and II on the pendulum through a change of friction
(the paper's Simulation). Measured by :func:`~nacjax.experiments.two_systems.run_two_systems`,
reported by :func:`nacjax.experiments.report.pendulum_report`."""

from __future__ import annotations

from nacjax.experiments import report
from nacjax.experiments.two_systems import two_systems_protocol

pendulum_friction = two_systems_protocol(report.pendulum_report)
