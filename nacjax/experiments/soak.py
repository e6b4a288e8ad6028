"""``baxter-soak``: a long run of ``baxter-exp2`` with a payload that keeps changing.

The paper's Experiment II schedule (payload from ``payload_s``, adaptation and
collection from 50 s, a regressor update every 25 s) continued for an hour, with
sensor noise and a new payload every ``payload_change_s`` seconds: the first is
``payload_kg``, the later ones are drawn uniformly from ``[0, payload_max_kg]``
with ``payload_seed``. The adaptation law defaults to σ-modification, the
configuration that stays bounded over long runs (``docs/reliability.md``);
``--set law.modifications=`` gives the paper's law.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from nacjax import plants
from nacjax.experiments.paper import IDEAL_BAXTER_DEVIATIONS, BaxterExp2Ideal
from nacjax.scenario.arms import BaxterPlantSection
from nacjax.scenario.common import ConfigError, check_positive, traced
from nacjax.scenario.sections import LawSection, RunSection

SOAK_DEVIATIONS = {
    **IDEAL_BAXTER_DEVIATIONS,
    "scenario": (
        "not in the paper: Experiment II continued for an hour with sensor noise and a "
        "payload that changes every payload_change_s seconds"
    ),
    "law.modifications": (
        "sigma (sigma = 0.05), not the paper's plain gradient law: over long runs the plain "
        "law lets the output layer drift and the error grow (docs/reliability.md)"
    ),
}


@dataclasses.dataclass(frozen=True)
class SoakPlantSection(BaxterPlantSection):
    """A new payload every ``payload_change_s``: the first ``payload_kg`` (at
    ``payload_s``), the later ones uniform in [0, ``payload_max_kg``] (``payload_seed``)."""

    # the payload is a schedule here (its leaf holds one mass per change)
    payload_kg: float = traced(0.0)
    payload_s: float = traced(math.inf)
    payload_change_s: float = 300.0
    payload_max_kg: float = traced(1.5)
    payload_seed: int = traced(0)

    def __post_init__(self):
        super().__post_init__()
        check_positive(self, "payload_change_s", "payload_max_kg")
        if not math.isfinite(self.payload_s):
            raise ConfigError("plant.payload_s must be finite (the first payload)")


@dataclasses.dataclass(frozen=True)
class BaxterSoak(BaxterExp2Ideal):
    """An hour of ``baxter-exp2`` with sensor noise and a payload that keeps changing."""

    name: ClassVar[str] = "baxter-soak"
    run: RunSection = dataclasses.replace(BaxterExp2Ideal.run, duration_s=3600.0)
    plant: SoakPlantSection = SoakPlantSection(
        **{**dataclasses.asdict(BaxterExp2Ideal.plant), "noise_q": 1e-4}
    )
    law: LawSection = dataclasses.replace(BaxterExp2Ideal.law, modifications="sigma", sigma=0.05)

    def payload_schedule(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times, masses)`` of the payload events; the count depends only on the
        duration and ``payload_change_s`` (static fields), so batches stack."""
        p = self.plant
        count = max(1, math.ceil(self.run.duration_s / p.payload_change_s))
        times = p.payload_s + p.payload_change_s * np.arange(count)
        rng = np.random.default_rng(p.payload_seed)
        masses = rng.uniform(0.0, p.payload_max_kg, count)
        masses[0] = p.payload_kg
        return times, masses

    def variation(self, plant):
        times, masses = self.payload_schedule()
        return plants.nominal(
            plant,
            payload_mass=masses,
            payload_time=times,
            noise_std_q=self.plant.noise_q,
            noise_std_qd=self.plant.noise_qd,
            **self.conditions(plant),
        )
