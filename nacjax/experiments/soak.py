"""``baxter-soak``: a long run of ``baxter-exp2`` with a payload that keeps changing.

The paper's Experiment II schedule (payload from ``payload_s``, adaptation and
collection from 50 s, a regressor update every 25 s) continued for an hour, with
sensor noise and a new payload every ``payload_change_s`` seconds: the first is
``payload_kg``, the later ones are drawn uniformly from ``[0, payload_max_kg]``
with ``payload_seed``. The adaptation law defaults to σ-modification, the
configuration that stays bounded over long runs (measured by
``python benchmarks/soak.py``); ``--set modifications=`` gives the paper's law.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from nacjax import plants
from nacjax.experiments.common import ConfigError, check_positive, traced
from nacjax.experiments.paper import IDEAL_BAXTER_DEVIATIONS, BaxterExp2Ideal

SOAK_DEVIATIONS = {
    **IDEAL_BAXTER_DEVIATIONS,
    "scenario": (
        "not in the paper: Experiment II continued for an hour with sensor noise and a "
        "payload that changes every payload_change_s seconds"
    ),
    "modifications": (
        "sigma (sigma = 0.05), not the paper's plain gradient law: over long runs the plain "
        "law lets the output layer drift and the error grow (docs/reliability.md)"
    ),
}


@dataclasses.dataclass(frozen=True)
class BaxterSoak(BaxterExp2Ideal):
    """An hour of ``baxter-exp2`` with sensor noise and a payload that keeps changing."""

    name: ClassVar[str] = "baxter-soak"
    duration_s: float = 3600.0
    noise_q: float = 1e-4
    modifications: str = "sigma"
    sigma: float = 0.05
    payload_change_s: float = 300.0
    payload_max_kg: float = traced(1.5)
    payload_seed: int = traced(0)

    def validate(self):
        super().validate()
        check_positive(self, "payload_change_s", "payload_max_kg")
        if not math.isfinite(self.payload_s):
            raise ConfigError(f"{self.name}: payload_s must be finite (the first payload)")

    def payload_schedule(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times, masses)`` of the payload events; the count depends only on the
        duration and ``payload_change_s`` (static fields), so batches stack."""
        count = max(1, math.ceil(self.duration_s / self.payload_change_s))
        times = self.payload_s + self.payload_change_s * np.arange(count)
        rng = np.random.default_rng(self.payload_seed)
        masses = rng.uniform(0.0, self.payload_max_kg, count)
        masses[0] = self.payload_kg
        return times, masses

    def variation(self, plant):
        times, masses = self.payload_schedule()
        return plants.nominal(
            plant,
            payload_mass=masses,
            payload_time=times,
            noise_std_q=self.noise_q,
            noise_std_qd=self.noise_qd,
        )
