"""``baxter-exp2`` and its variants: systems I and II on Baxter with a payload (the
paper's Experiment II). Measured by
:func:`~nacjax.experiments.two_systems.run_two_systems`, reported by
:func:`nacjax.experiments.report.exp2_report`."""

from __future__ import annotations

from nacjax.experiments import report
from nacjax.experiments.two_systems import two_systems_protocol

baxter_exp2 = two_systems_protocol(report.exp2_report)
