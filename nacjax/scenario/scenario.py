"""The scenario base: its sections, and how they become a program.

Subclasses set ``name``, the defaults of their sections (their own plant and
reference sections among them) and how the plant, reference and variation are
made; this class turns the sections into the controller, the loop and slow-loop
configs and the traced inputs, each job in a module of its own (its methods are
theirs): building the plant, network and controller (:mod:`~nacjax.scenario.build`),
lowering to the library's configs (:mod:`~nacjax.scenario.lower`), the traced inputs
(:mod:`~nacjax.scenario.inputs`) and an arm of one's own
(:mod:`~nacjax.scenario.own_arm`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import ClassVar

import numpy as np

from nacjax import controllers, plants, references
from nacjax.loops.fast import LoopConfig
from nacjax.loops.slow import SlowConfig, SlowSchedule
from nacjax.scenario import build, inputs, lower, own_arm
from nacjax.scenario.build import physics_for
from nacjax.scenario.common import ConfigError, check_multiple
from nacjax.scenario.sections import (
    ControllerSection,
    LawSection,
    PlantSection,
    ReferenceSection,
    RunSection,
    ScheduleSection,
    UpdateSection,
)

__all__ = ["Scenario", "physics_for", "variant"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A scenario: one section per concern (subclasses give the paper's values).

    ``run`` (horizon, rates, seed), ``plant`` (its variations: friction, payload,
    sensor noise), ``reference`` (the trajectory), ``controller`` (eq. 4 or 6 and
    its gains), ``law`` (the adaptation of â and its gains), ``schedule`` (when the
    slow loop records and updates), ``update`` (one slow update). See
    :mod:`nacjax.scenario.sections` for the fields of each.
    """

    name: ClassVar[str] = ""
    slow_loop: ClassVar[bool] = True
    # a variant's scenario and the values it changes (:func:`variant`)
    base: ClassVar[str | None] = None
    overrides: ClassVar[dict] = {}
    # flat names of earlier versions -> paths (``config.json`` files recorded then)
    renamed: ClassVar[dict] = {"controller": "controller.kind", "update_steps": "update.steps"}

    # The sections whose traced fields each part of a rollout's traced inputs reads
    # (static fields hold one value across a batch): ``batch_inputs`` builds a part
    # once per distinct value of its sections, not once per rollout. A subclass whose
    # part reads another section names it here.
    input_reads: ClassVar[dict] = {
        "reference": ("reference",),
        "variation": ("plant",),
        "gains": ("controller", "law"),
        "schedule": ("schedule", "update"),
    }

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
    def shipped_plant(self) -> plants.Plant:
        """The scenario's own arm (used where ``plant.model`` is empty)."""
        raise NotImplementedError

    def make_reference(self, plant):
        raise NotImplementedError

    def variation(self, plant) -> plants.Variation:
        return plants.nominal(
            plant, noise_std_q=self.plant.noise_q, noise_std_qd=self.plant.noise_qd
        )

    def initial_position(self, plant, reference):
        """Where the arm starts: the reference at ``t = 0`` (a reference with leading
        axes gives positions with the same axes)."""
        return references.initial_position(reference)

    def static_extras(self) -> tuple:
        """``((name, value), ...)``: what this config derives from traced fields that
        changes the program's shape (here, whether the plant carries a reality gap), so
        that configs differing in it do not share a program."""
        gapped = getattr(self.plant, "gapped", None)
        return () if gapped is None else (("plant.gapped", bool(gapped)),)

    def windows(self) -> list[list[float]]:
        """The ``[start, end]`` (s) of the windows the protocol's tables report (here the
        whole run; the two-systems scenarios cut it into their windows)."""
        return [[0.0, self.run.duration_s]]

    def events(self) -> dict[str, float]:
        """``{path: time}`` of the scenario's events (s), for the warning when one falls
        after the end; subclasses add their own (a payload, a friction change)."""
        ev = {"law.adapt_on_s": self.law.adapt_on_s}
        if self.slow_loop and self.schedule.online_learning:
            ev["schedule.first_update_s"] = self.schedule.first_update_s
        return ev

    # ---- a model of your own, and the checks before anything compiles ----------------
    def on_model(self, path):
        """This scenario on an MJCF of your own (:func:`~nacjax.scenario.own_arm.on_model`:
        the ideal drive, the supervisor on, the gains on its joints, the velocity gains
        capped where its sampled loop would go unstable)."""
        return own_arm.on_model(self, path)

    def preflight(self):
        """Build the plant, controller and one rollout's inputs, and check that they fit
        together (:func:`~nacjax.scenario.build.preflight`). Returns the plant."""
        return build.preflight(self)

    def warnings(self) -> list[str]:
        """What makes a run's numbers mean less than they seem (an event after the end)."""
        end = self.run.duration_s
        return [
            f"{path} = {t:g} s is not before the end (run.duration_s = {end:g} s): "
            "that event never happens in this run"
            for path, t in self.events().items()
            if math.isfinite(t) and t >= end
        ]

    # ---- derived ----------------------------------------------------------------------
    def make_plant(self) -> plants.Plant:
        """The plant at the control rate (:func:`~nacjax.scenario.build.make_plant`)."""
        return build.make_plant(self)

    def identified_variation(self, plant) -> plants.Variation:
        """The scenario's variation, with ``plant.identified``'s friction and payload."""
        return build.identified_variation(self, plant)

    @property
    def n_ticks(self) -> int:
        return round(self.run.duration_s * self.run.control_hz)

    def loop(self) -> LoopConfig:
        return lower.loop(self)

    def slow(self) -> SlowConfig:
        return lower.slow(self)

    def network_and_params(self, plant=None):
        """``(network, params)`` of the adaptive controller (``None, None`` for PD;
        :func:`~nacjax.scenario.build.network_and_params`)."""
        return build.network_and_params(self, plant)

    def make_controller(self, plant):
        return build.make_controller(self, plant)

    def supervisor(self) -> tuple[float, int] | None:
        """``(error_bound, limit_ticks)`` of the supervisor, or ``None`` (off)."""
        return build.supervisor(self)

    def gains(self, n: int) -> controllers.Gains:
        """The gains for ``n`` joints, from the fields' declared leaves
        (:func:`~nacjax.scenario.lower.gains`)."""
        return lower.gains(self, n)

    def traced_inputs(self, plant):
        """``(RolloutInputs, SlowSchedule)`` of this config (one rollout)."""
        return inputs.traced_inputs(self, plant)

    def input_part(self, part: str, plant):
        """One part of this config's traced inputs (``input_reads`` names them;
        :func:`~nacjax.scenario.inputs.input_part`)."""
        return inputs.input_part(self, part, plant)

    def input_parts(self, part: str, configs: list, plant):
        """:meth:`input_part` of each of ``configs`` (configs of one program), stacked on a
        leading axis (NumPy). Here one config after another; a scenario that can build a
        part for many configs at once (its references) does so."""
        return inputs.input_parts(part, configs, plant)

    def slow_schedule(self) -> SlowSchedule:
        """When the slow loop collects and updates, from the fields' declared leaves
        (:func:`~nacjax.scenario.lower.schedule`)."""
        return lower.schedule(self)

    def update_ticks(self) -> np.ndarray:
        """The ticks at which slow updates start (block ends before the run's end)."""
        return lower.update_ticks(self)

    def metric_stride(self) -> int:
        s = self.run.control_hz / self.run.metric_hz
        if abs(s - round(s)) > 1e-6 or s < 1:
            raise ConfigError(f"{self.name}: run.control_hz must be a multiple of run.metric_hz")
        return round(s)

    def samples(self, t, e):
        """The log's ``(t, e)`` at the metric rate (every ``metric_stride``-th tick)."""
        k = self.metric_stride()
        return np.asarray(t)[::k], np.asarray(e, dtype=np.float64)[::k]


def variant(
    base: type[Scenario], name: str, overrides: dict, doc: str, module: str | None = None
) -> type[Scenario]:
    """Scenario ``name``: ``base`` with the section defaults of ``overrides`` (field path
    -> value, as ``--set`` takes them), described by ``doc``. Its ``base`` and
    ``overrides`` stay on the class, so a variant is its base and a few values.
    ``module``: where the class is bound to its name (default: the caller's), so a
    config of it pickles (the real-time runner's processes take one)."""
    if module is None:
        module = sys._getframe(1).f_globals["__name__"]
    sections = {}
    for path, value in overrides.items():
        section, _, field = path.partition(".")
        current = sections.get(section, getattr(base, section))
        sections[section] = dataclasses.replace(current, **{field: value})
    namespace = {
        "__doc__": doc,
        "__module__": module,
        "__annotations__": {s: type(v) for s, v in sections.items()},
        "name": name,
        "base": base.name,
        "overrides": dict(overrides),
        **sections,
    }
    title = "".join(w.capitalize() for w in name.split("-"))
    return dataclasses.dataclass(frozen=True)(type(title, (base,), namespace))
