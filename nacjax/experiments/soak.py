"""``baxter-soak``: a long run of ``baxter-exp2`` with a payload that keeps changing.

The paper's Experiment II schedule (payload from ``payload_s``, adaptation and
collection from 50 s, a regressor update every 25 s) continued for an hour, with
sensor noise and a new payload every ``payload_change_s`` seconds: the first is
``payload_kg``, the later ones are drawn uniformly from ``[0, payload_max_kg]``
with ``payload_seed``. The adaptation law defaults to σ-modification, the
configuration that stays bounded over long runs (``docs/reliability.md``);
``--set law.modifications=`` gives the paper's law.

Its protocol (:func:`baxter_soak`) runs the hour as one rollout with the per-block log
and reports each window's error, ``‖â‖`` and the regressor's weight norm.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import ClassVar, NamedTuple

import jax
import numpy as np

from nacjax import plants, progress
from nacjax.experiments import report
from nacjax.experiments.paper import IDEAL_BAXTER_DEVIATIONS, BaxterExp2Ideal
from nacjax.metrics import at_window_ends, block_window_frobenius
from nacjax.scenario.arms import BaxterPlantSection
from nacjax.scenario.common import ConfigError, check_positive, traced
from nacjax.scenario.program import batch_inputs, program
from nacjax.scenario.results import ProtocolResult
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


class SoakRun(NamedTuple):
    """What :func:`measure_soak` measured over the hour: per window (``windows``) the
    error's Frobenius norm, ``‖â‖`` and the regressor's weight norm at its end; the
    payload events; the largest error and whether the run ``diverged``; the slow
    updates run, accepted and their weight changes; the ``wall`` seconds."""

    joints: list
    windows: list
    law: str
    frobenius: list
    a_norm: list
    regressor_norm: list
    payload_times: np.ndarray
    payload_masses: np.ndarray
    max_abs_error: float
    diverged: bool
    updates_run: int
    updates_accepted: int
    weight_change: list
    wall: float


def measure_soak(config) -> SoakRun:
    """One rollout of ``config`` with the per-block log (an hour's per-tick log would not
    fit), reduced to its windows."""
    t0 = time.perf_counter()
    progress.say(f"{config.name}: compiling and running {config.run.duration_s:g} s …")
    with progress.live():
        plant, _, fn = program(config, log="blocks")
    inputs, schedule = batch_inputs([config])
    _, blocks, updates = fn(inputs, schedule)
    blocks = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], blocks)
    updates = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], updates)
    wall = time.perf_counter() - t0
    progress.say(f"{config.name}: done in {wall:.1f} s")
    windows, block_s = config.windows(), config.schedule.block_s
    times, masses = config.payload_schedule()
    e_max = float(np.max(blocks.e_abs_max))
    due = updates.due
    return SoakRun(
        joints=list(plant.joint_names),
        windows=windows,
        law=config.law.modifications or "paper",
        frobenius=block_window_frobenius(blocks.e_sq, block_s, windows),
        a_norm=at_window_ends(blocks.a_norm, block_s, windows),
        regressor_norm=at_window_ends(updates.regressor_norm, block_s, windows),
        payload_times=times,
        payload_masses=masses,
        max_abs_error=e_max,
        diverged=(not bool(np.all(blocks.finite))) or e_max > config.run.divergence_bound,
        updates_run=int(due.sum()),
        updates_accepted=int((updates.accepted & due).sum()),
        weight_change=updates.weight_change[due].tolist(),
        wall=wall,
    )


def baxter_soak(config, out: Path) -> ProtocolResult:
    """The protocol: measure, report (``table.md``'s line, ``metrics.json``,
    ``soak.png``); the run diverged or not."""
    result = measure_soak(config)
    metrics, lines = report.soak_report(config, result, out)
    return ProtocolResult(metrics, lines, diverged=(config.name,) if result.diverged else ())
