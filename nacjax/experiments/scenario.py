"""The scenario base: its sections, and how they become a program.

Subclasses set ``name``, the defaults of their sections (their own plant and
reference sections among them) and how the plant, reference and variation are
made; this class turns the sections into the controller, the loop and slow-loop
configs and the traced inputs.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from nacjax import controllers, plants
from nacjax.adaptation import AdaptationConfig, adaptation_gains
from nacjax.experiments.common import ConfigError, check_multiple, load_network, per_joint
from nacjax.experiments.sections import (
    ControllerSection,
    LawSection,
    PlantSection,
    ReferenceSection,
    RunSection,
    ScheduleSection,
    UpdateSection,
)
from nacjax.loops.fast import LoopConfig, make_inputs
from nacjax.loops.slow import (
    OnlineConfig,
    OnlineSchedule,
    ScheduleTicks,
    online_schedule,
    schedule_ticks,
    update_due,
)
from nacjax.loops.slow_update import SlowUpdateConfig


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A scenario: one section per concern (subclasses give the paper's values).

    ``run`` (horizon, rates, seed), ``plant`` (its variations: friction, payload,
    sensor noise), ``reference`` (the trajectory), ``controller`` (eq. 4 or 6 and
    its gains), ``law`` (the adaptation of â and its gains), ``schedule`` (when the
    slow loop records and updates), ``update`` (one slow update). See
    :mod:`nacjax.experiments.sections` for the fields of each.
    """

    name: ClassVar[str] = ""
    learning: ClassVar[bool] = True
    # flat names of earlier versions -> paths (``config.json`` files recorded then)
    renamed: ClassVar[dict] = {"controller": "controller.kind", "update_steps": "update.steps"}

    run: RunSection = RunSection()
    plant: PlantSection = PlantSection()
    reference: ReferenceSection = ReferenceSection()
    controller: ControllerSection = ControllerSection()
    law: LawSection = LawSection()
    schedule: ScheduleSection = ScheduleSection()
    update: UpdateSection = UpdateSection()

    def __post_init__(self):
        self.validate()

    # ---- checks across sections -----------------------------------------------------
    def validate(self):
        run, sched = self.run, self.schedule
        check_multiple(sched, "block_s", 1.0 / run.control_hz, "the control period")
        check_multiple(run, "duration_s", sched.block_s, "schedule.block_s")
        stride = run.control_hz / sched.buffer_hz
        if abs(stride - round(stride)) > 1e-6:
            raise ConfigError(
                f"{self.name}: run.control_hz must be a multiple of schedule.buffer_hz"
            )

    # ---- what subclasses provide ---------------------------------------------------
    def make_plant(self) -> plants.Plant:
        raise NotImplementedError

    def make_reference(self, plant):
        raise NotImplementedError

    def variation(self, plant) -> plants.Variation:
        return plants.nominal(
            plant, noise_std_q=self.plant.noise_q, noise_std_qd=self.plant.noise_qd
        )

    def initial_position(self, plant, reference):
        return reference(0.0).q

    # ---- derived ----------------------------------------------------------------------
    @property
    def n_ticks(self) -> int:
        return round(self.run.duration_s * self.run.control_hz)

    def loop(self) -> LoopConfig:
        return LoopConfig(n_ticks=self.n_ticks)

    def online(self) -> OnlineConfig:
        sched, hz = self.schedule, self.run.control_hz
        return OnlineConfig(
            block_ticks=round(sched.block_s * hz),
            buffer_capacity=round(sched.buffer_s * sched.buffer_hz),
            buffer_stride=round(hz / sched.buffer_hz),
            update=SlowUpdateConfig(steps=self.update.steps, batch_size=self.update.batch_size),
        )

    def network_and_params(self):
        c = self.controller
        return load_network(c.network) if c.kind == "adaptive" else (None, None)

    def make_controller(self, plant):
        net, _ = self.network_and_params()
        return controllers.make_controller(
            net,
            kind=self.controller.kind,
            switching=self.controller.switching,
            adaptation=AdaptationConfig(self.law.modification_tuple()),
            plant=plant,
        )

    def gains(self, n: int) -> controllers.Gains:
        c, law = self.controller, self.law
        return controllers.Gains(
            pd=controllers.pd_gains(n, c.k1, c.k2),
            adaptive=controllers.adaptive_gains(
                n, lam=per_joint(c, "lam", n), ks=per_joint(c, "ks", n), k=c.k, phi=c.phi
            ),
            adaptation=adaptation_gains(
                P=law.P, sigma=law.sigma, dead_zone=law.dead_zone, radius=law.radius
            ),
        )

    def traced_inputs(self, plant):
        """``(RolloutInputs, OnlineSchedule)`` of this config (one rollout)."""
        _, params = self.network_and_params()
        ref = self.make_reference(plant)
        inputs = make_inputs(
            plant,
            ref,
            self.gains(plant.n_joints),
            variation=self.variation(plant),
            net=params,
            adapt_on_time=self.law.adapt_on_s,
            q0=self.initial_position(plant, ref),
            seed=self.run.seed,
        )
        return inputs, self.online_schedule()

    def online_schedule(self) -> OnlineSchedule:
        """When the slow loop collects and updates (no update without online learning)."""
        sched, upd = self.schedule, self.update
        first = sched.first_update_s if sched.online_learning else math.inf
        return online_schedule(
            collect_on_time=sched.collect_on_s,
            first_update_time=max(first, sched.collect_on_s),
            period=sched.slow_period_s,
            latency=sched.latency_s,
            learning_rate=upd.learning_rate,
            prox=upd.prox,
            l2=upd.l2,
        )

    def update_ticks(self) -> np.ndarray:
        """The ticks at which slow updates start (block ends before the run's end)."""
        ticks = schedule_ticks(self.online_schedule(), 1.0 / self.run.control_hz)
        ticks = ScheduleTicks(*(np.asarray(x) for x in ticks))
        bt = self.online().block_ticks
        ends = np.arange(bt, self.n_ticks, bt)
        return ends[update_due(ticks, ends)]

    def metric_stride(self) -> int:
        s = self.run.control_hz / self.run.metric_hz
        if abs(s - round(s)) > 1e-6 or s < 1:
            raise ConfigError(f"{self.name}: run.control_hz must be a multiple of run.metric_hz")
        return round(s)

    def samples(self, t, e):
        """The log's ``(t, e)`` at the metric rate (every ``metric_stride``-th tick)."""
        k = self.metric_stride()
        return np.asarray(t)[::k], np.asarray(e, dtype=np.float64)[::k]
