"""The shipped arms as scenario bases: the pendulum's and Baxter's plant and reference
sections, and :class:`Baxter`, Baxter's left arm with the paper's gains, which the
paper's Baxter experiments and the comparison derive from."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax
import numpy as np

from nacjax import plants, references
from nacjax.adaptation import PAPER_P
from nacjax.controllers.adaptive import PAPER_KS, PAPER_LAMBDA
from nacjax.scenario import randomize
from nacjax.scenario.common import ConfigError, check_positive, traced
from nacjax.scenario.scenario import Scenario
from nacjax.scenario.sections import (
    ControllerSection,
    LawSection,
    PlantSection,
    ReferenceSection,
    RunSection,
    UpdateSection,
)


@dataclasses.dataclass(frozen=True)
class PendulumPlantSection(PlantSection):
    """The pendulum's friction: viscous + Coulomb until ``friction_switch_s``, then
    Stribeck (``static_after`` at rest, falling to ``coulomb_after`` over
    ``stribeck_velocity``)."""

    friction_switch_s: float = traced(5.0, at="inputs.variation.friction_switch_time")
    viscous_before: float = traced(0.02, at="inputs.variation.friction_before.viscous")
    coulomb_before: float = traced(0.02)  # its Coulomb and static friction
    viscous_after: float = traced(0.3, at="inputs.variation.friction_after.viscous")
    coulomb_after: float = traced(0.4, at="inputs.variation.friction_after.coulomb")
    static_after: float = traced(1.0, at="inputs.variation.friction_after.static")
    stribeck_velocity: float = traced(0.1, at="inputs.variation.friction_after.stribeck_velocity")

    def __post_init__(self):
        super().__post_init__()
        check_positive(self, "stribeck_velocity")
        check_positive(
            self,
            "viscous_before",
            "coulomb_before",
            "viscous_after",
            "coulomb_after",
            allow_zero=True,
        )
        if self.static_after < self.coulomb_after:
            raise ConfigError("plant.static_after must be >= coulomb_after")


@dataclasses.dataclass(frozen=True)
class SinusoidSection(ReferenceSection):
    """``amplitude`` sin(2π ``frequency_hz`` t), starting ``initial_error`` away."""

    amplitude: float = traced(0.5)
    frequency_hz: float = traced(0.25)
    initial_error: float = traced(0.25)

    def __post_init__(self):
        check_positive(self, "amplitude", "frequency_hz")


@dataclasses.dataclass(frozen=True)
class BaxterPlantSection(PlantSection):
    """``drive``: ``'rethink'`` (the calibrated servo between command and spring; its
    alternative fits ``'rethink-viscous'``, ``'rethink-latency'``) or ``'ideal'`` (eq. 1; the only one for a ``model`` of your own); a payload of
    ``payload_kg`` at the gripper from ``payload_s``; the conditions a model does not
    know: ``stiffness_scale`` (every spring's stiffness times this), the joint friction
    (the model's joint damping and the drive's losses) times ``friction_scale`` from
    ``friction_switch_s``, and a
    reality gap: every link's mass, centre of mass and inertia scaled by factors drawn
    from ``U(1 − gap, 1 + gap)`` with ``gap_seed`` (:func:`nacjax.plants.inertial.draw_gap`;
    the controller's models, the network's data and the drive's feedforward keep the
    nominal arm). ``gap_stages``: the program carries the gap's stages at ``gap = 0``
    too, so that conditions with and without a gap share one program; a gap runs on
    MJX (``run.physics`` ``'auto'`` picks it)."""

    has_drive: ClassVar[bool] = True
    drive: str = "rethink"
    payload_kg: float = traced(0.0, at="inputs.variation.payload_mass")
    payload_s: float = traced(math.inf, at="inputs.variation.payload_time")
    stiffness_scale: float = traced(1.0)
    friction_scale: float = traced(1.0)
    friction_switch_s: float = traced(math.inf, at="inputs.variation.friction_switch_time")
    gap: float = traced(0.0)
    gap_seed: int = traced(0)
    gap_stages: bool = False

    @property
    def gapped(self) -> bool:
        """Whether the variation carries a reality gap (and the program its stages)."""
        return self.gap_stages or self.gap > 0

    def payload(self) -> tuple[float, float]:
        return self.payload_kg, self.payload_s

    def __post_init__(self):
        super().__post_init__()
        if self.drive not in ("ideal", *plants.BAXTER_DRIVES):
            raise ConfigError(
                f"plant.drive must be 'ideal' or one of {sorted(plants.BAXTER_DRIVES)}, "
                f"got {self.drive!r}"
            )
        if self.model and self.drive != "ideal":
            raise ConfigError(
                "plant.drive 'rethink' is Baxter's calibrated drive; a model of your own "
                "(plant.model) runs on the ideal drive: --set plant.drive=ideal"
            )
        check_positive(self, "payload_kg", allow_zero=True)
        check_positive(self, "payload_s", allow_zero=True, allow_inf=True)
        check_positive(self, "stiffness_scale", "friction_scale")
        check_positive(self, "friction_switch_s", allow_zero=True, allow_inf=True)
        if not 0.0 <= self.gap < 1.0:
            raise ConfigError(f"plant.gap must be in [0, 1), got {self.gap}")
        if self.gap_seed < 0 or float(self.gap_seed) != int(self.gap_seed):
            raise ConfigError(f"plant.gap_seed must be an integer >= 0, got {self.gap_seed}")


@dataclasses.dataclass(frozen=True)
class RandomSinusoidSection(ReferenceSection):
    """Sums of sinusoids per joint drawn with ``seed``, frequencies in
    [``freq_min_hz``, ``freq_max_hz``], filling ``fill`` of each joint's range."""

    seed: int = traced(101)
    fill: float = 0.4
    freq_min_hz: float = 0.1
    freq_max_hz: float = 0.25
    # reference seeds the tables also report over, beside ``seed`` (their median and
    # range), so that a reader sees what does not rest on one trajectory; () for none
    more_seeds: tuple[int, ...] = (102, 103, 104, 105, 106)

    def other_seeds(self) -> tuple[int, ...]:
        return tuple(int(s) for s in self.more_seeds)

    def __post_init__(self):
        check_positive(self, "fill", "freq_min_hz", "freq_max_hz")
        if any(float(s) != int(s) or s < 0 for s in self.more_seeds):
            raise ConfigError(
                f"reference.more_seeds must be integers >= 0, got {list(self.more_seeds)}"
            )


@dataclasses.dataclass(frozen=True)
class Baxter(Scenario):
    """Baxter's left arm with the paper's gains."""

    renamed: ClassVar[dict] = {
        **Scenario.renamed,
        "seed": "run.seed",
        "ref_seed": "reference.seed",
        "ref_fill": "reference.fill",
        "ref_freq_min_hz": "reference.freq_min_hz",
        "ref_freq_max_hz": "reference.freq_max_hz",
    }

    run: RunSection = RunSection(duration_s=25.0)
    plant: BaxterPlantSection = BaxterPlantSection()
    reference: RandomSinusoidSection = RandomSinusoidSection()
    controller: ControllerSection = ControllerSection(
        network="baxter-rethink", lam=PAPER_LAMBDA, ks=PAPER_KS
    )
    law: LawSection = LawSection(P=PAPER_P, modifications="normalised")
    update: UpdateSection = UpdateSection(steps=100, learning_rate=3e-4, prox=1.0, holdout=5)

    def shipped_plant(self):
        return plants.baxter(control_dt=1.0 / self.run.control_hz, drive=self.plant.drive)

    def make_reference(self, plant):
        return jax.tree_util.tree_map(
            lambda x: x[0], self._references([self.reference.seed], plant)
        )

    def input_parts(self, part, configs, plant):
        """The references of a batch drawn at once (:func:`references.random_sinusoids_batch`)."""
        if part != "reference":
            return super().input_parts(part, configs, plant)
        ref = self._references([c.reference.seed for c in configs], plant)
        return ref, self.initial_position(plant, ref)

    def _references(self, seeds, plant):
        r = self.reference  # fill and frequencies are static: one value for the batch
        return references.random_sinusoids_batch(
            seeds,
            np.asarray(plant.joint_range),
            freq_range=(r.freq_min_hz, r.freq_max_hz),
            fill=r.fill,
        )

    def variation(self, plant):
        p = self.plant
        return plants.nominal(
            plant,
            payload_mass=p.payload_kg,
            payload_time=p.payload_s,
            noise_std_q=p.noise_q,
            noise_std_qd=p.noise_qd,
            **self.conditions(plant),
        )

    def conditions(self, plant) -> dict:
        """The variation's fields of the conditions a model does not know (springs,
        friction, reality gap), as keyword arguments of :func:`nacjax.plants.nominal`
        (:func:`nacjax.scenario.randomize.plant_fields`)."""
        return randomize.plant_fields(plant, self.plant)

    def events(self):
        ev = super().events()
        if self.plant.payload_kg:
            ev["plant.payload_s"] = self.plant.payload_s
        if self.plant.friction_scale != 1.0:
            ev["plant.friction_switch_s"] = self.plant.friction_switch_s
        return ev
