"""The paper's three scenarios as configs, the paper's values as defaults.

Where this plant cannot use a published value, the default differs and says
why in its deviations (``*_DEVIATIONS``, registered with the scenario in
:mod:`nacjax.experiments.registry` and written into every ``config.json``).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import ClassVar

import jax
import numpy as np

from nacjax import plants, references
from nacjax.controllers.adaptive import PAPER_KS, PAPER_LAMBDA
from nacjax.experiments.common import ConfigError, check_positive, traced
from nacjax.experiments.scenario import Scenario, variant
from nacjax.experiments.sections import (
    ControllerSection,
    LawSection,
    PlantSection,
    ReferenceSection,
    RunSection,
    ScheduleSection,
    UpdateSection,
)
from nacjax.plants import inertial

# The scenarios on the ideal plant (eq. 1, the command on the spring at once):
# baxter-exp1-ideal, baxter-exp2-ideal and the tuned ones
IDEAL_BAXTER_DEVIATIONS = {
    "plant.drive": (
        "ideal: the paper's eq. 1, the motor position command on the spring at once "
        "(no servo, no joint friction beyond the MJCF's damping). On this plant the PD "
        "baseline is 5-26x better than on the real arm (docs/training.md)."
    ),
    "run.control_hz": (
        "500, not the paper's 100: with the URDF's link inertias the velocity feedback "
        "of the paper's gains (K2 = 0.1, K_s s) is unstable under a 100 Hz zero-order "
        "hold on e0, e1, w0, w1, w2 (per-sample gain K2 k_p dt / I_ii > 2; measured, "
        "docs/traps.md); at 500 Hz the same gains are stable. Error norms still "
        "use the samples at 100 Hz (metric_hz), as the paper's table; the buffer "
        "records at 100 Hz (buffer_hz)."
    ),
    "controller.k": (
        "0, not the paper's 5: a switching term of 5 rad (the joint ranges are 3-6 rad) "
        "saturates every command; set k and phi to study it."
    ),
    "controller.switching": "saturation (boundary layer phi), so that k > 0 does not chatter",
    "law.P": (
        "0.005, not the paper's 0.05: P scales with the network's output size, which "
        "differs from the paper's. Measured on baxter-exp2-ideal (--set P=0.05): with "
        "P = 0.05 turning adaptation on raises the [50,75] s Frobenius error from 14.5 "
        "to 17.7 rad and online learning makes it worse still; with 0.005 it falls to 9.3."
    ),
    "update.learning_rate, update.steps": "3e-4 and 100 Adam steps per update (the paper's are not given)",
}

# baxter-exp1 and baxter-exp2: the arm with the drive calibrated on the paper's PD
# baseline, at the paper's 100 Hz with the paper's gains
BAXTER_DEVIATIONS = {
    "plant.drive": (
        "rethink: a per-joint motor servo (time constant 0.06-0.6 s) with gravity "
        "compensation and damping across the spring between the command and the spring "
        "(nacjax/plants/drive.py; its gravity compensation is the arm's own, without the "
        "payload), fitted to the paper's PD column only - its l2, l-inf "
        "and peak/RMS per joint (assets/baxter_drive.json, scripts/calibrate_baxter.py); "
        "the adaptive controller played no part in it. rethink-viscous and "
        "rethink-latency fit the same column with joint friction or a tick of latency."
    ),
    "controller.network": (
        "baxter-rethink: the paper's network and recipe (30 sinusoids x 2500 set-points "
        "at 100 Hz, spline acceleration, Adam 1e-3, batch 256), trained on this plant; "
        "100 epochs, not 5 (docs/training.md)"
    ),
    "controller.k": IDEAL_BAXTER_DEVIATIONS["controller.k"],
    "law.modifications": (
        "normalised (gamma = 1), with the paper's P = 0.05: the paper's law moves joint i "
        "at the rate P |Y_i|^2, which depends on the network's scale; normalised, the rate "
        "is P |Y_i|^2 / (1 + |Y|^2) < P, whatever the network. With the plain law the "
        "paper's P is 246 % worse than PD on baxter-exp1 on this plant; the first "
        "calibration's runs used P = 1e-4 with the plain law (80 % better on this plant)."
    ),
    "controller.switching": IDEAL_BAXTER_DEVIATIONS["controller.switching"],
    "update.learning_rate, update.steps": IDEAL_BAXTER_DEVIATIONS[
        "update.learning_rate, update.steps"
    ],
    "update.holdout": (
        "5: every 5th second of the buffer is held out of each slow update, which is kept "
        "only if it lowers the error there (the paper keeps every update). On baxter-exp2 "
        "it lowers I's [75,100] s error over seeds 102-106 from 1.61 to 1.36 (median) and "
        "leaves [100,125] s as it was (studies/slow_updates)."
    ),
    "update.prox": (
        "1, not 1e-3: the pull of each update towards the weights before it. Chosen on "
        "seeds 202 and 102-106 among 1e-3, 0.1, 1, 3 and 10 (with 1e-3 the updates double "
        "I's median last-window error, by e0); on seeds 107-111, which the choice did not "
        "see, I ends 12 % and 36 % below II in the last two windows (studies/slow_updates)."
    ),
}

PENDULUM_DEVIATIONS = {
    "gains": (
        "the paper gives no pendulum gains; lam, ks, P, the update settings and the "
        "friction values are this project's choice"
    ),
}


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
class PendulumFriction(Scenario):
    """Paper, Simulation: systems I (online learning) and II (none) on the pendulum.

    0-5 s trained network, â fixed; at ``plant.friction_switch_s`` the friction
    changes from viscous + Coulomb to Stribeck; at ``law.adapt_on_s`` adaptation and
    data collection start; from ``schedule.first_update_s`` a regressor update every
    ``slow_period_s`` (taking effect ``latency_s`` later: 21.5, 27.5, 33.5 s …).
    """

    name: ClassVar[str] = "pendulum-friction"
    run: RunSection = RunSection(duration_s=45.0, window_s=6.0)
    plant: PendulumPlantSection = PendulumPlantSection()
    reference: SinusoidSection = SinusoidSection()
    controller: ControllerSection = ControllerSection(network="pendulum", lam=(5.0,), ks=(0.05,))
    law: LawSection = LawSection(P=0.01, adapt_on_s=15.0)
    schedule: ScheduleSection = ScheduleSection(
        collect_on_s=15.0, first_update_s=21.0, slow_period_s=6.0, latency_s=0.5, buffer_s=6.0
    )
    update: UpdateSection = UpdateSection(steps=200, learning_rate=3e-4, prox=0.0)

    def shipped_plant(self):
        return plants.pendulum(control_dt=1.0 / self.run.control_hz)

    def make_reference(self, plant):
        """The same sinusoid on every joint (one joint: the pendulum's)."""
        n, r = plant.n_joints, self.reference
        return references.sinusoids([r.amplitude] * n, [r.frequency_hz] * n)

    def initial_position(self, plant, reference):
        return references.initial_position(reference) + np.float32(self.reference.initial_error)

    def variation(self, plant):
        p, n = self.plant, plant.n_joints
        return plants.nominal(
            plant,
            friction_before=plants.viscous_coulomb(n, p.viscous_before, p.coulomb_before),
            friction_after=plants.stribeck(
                n, p.viscous_after, p.coulomb_after, p.static_after, p.stribeck_velocity
            ),
            friction_switch_time=p.friction_switch_s,
            noise_std_q=p.noise_q,
            noise_std_qd=p.noise_qd,
        )

    def events(self):
        return {**super().events(), "plant.friction_switch_s": self.plant.friction_switch_s}

    def windows(self):
        """[2 s, friction switch, adaptation on, first update, then every ``window_s``]."""
        first, end = self.schedule.first_update_s, self.run.duration_s
        edges = [2.0, self.plant.friction_switch_s, self.law.adapt_on_s, first]
        t = first + self.run.window_s
        while t < end - 1e-9:
            edges.append(t)
            t += self.run.window_s
        edges.append(end)
        edges = sorted({e for e in edges if 0 <= e <= end})
        return [[a, b] for a, b in itertools.pairwise(edges)]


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
class _Baxter(Scenario):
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
    law: LawSection = LawSection(P=0.05, modifications="normalised")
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
        friction, reality gap), as keyword arguments of :func:`nacjax.plants.nominal`."""
        p = self.plant
        # the switch time always (a traced leaf); the friction after it where it changes
        out = {"stiffness_scale": p.stiffness_scale, "friction_switch_time": p.friction_switch_s}
        if p.friction_scale != 1.0:
            # the joint's friction times friction_scale from the switch: the model's joint
            # damping (viscous) and the drive's losses, the extra as friction after it
            more = p.friction_scale - 1.0
            m = plant.model
            dofs = np.asarray(m.jnt_dofadr)[np.asarray(m.actuator_trnid)[:, 0]]
            damping = np.asarray(m.dof_damping, np.float32)[dofs]
            if plant.drive is not None:
                losses = plant.drive.losses
                out["friction_after"] = losses.replace(
                    viscous=(losses.viscous + damping) * more,
                    coulomb=losses.coulomb * more,
                    static=losses.static * more,
                )
            else:
                out["friction_after"] = plants.viscous_coulomb(plant.n_joints, damping * more)
        if p.gapped:
            out["gap"] = inertial.draw_gap(
                plant.model, p.gap, p.gap_seed, keep=(plant.payload_body,)
            )
        return out

    def events(self):
        ev = super().events()
        if self.plant.payload_kg:
            ev["plant.payload_s"] = self.plant.payload_s
        if self.plant.friction_scale != 1.0:
            ev["plant.friction_switch_s"] = self.plant.friction_switch_s
        return ev


@dataclasses.dataclass(frozen=True)
class BaxterExp1(_Baxter):
    """Paper, Experiment I: PD baseline against the adaptive controller, no online learning."""

    name: ClassVar[str] = "baxter-exp1"
    slow_loop: ClassVar[bool] = False


@dataclasses.dataclass(frozen=True)
class BaxterExp2(_Baxter):
    """Paper, Experiment II: systems I (online learning) and II (none) with a payload.

    0-25 s â fixed; at 25 s a 0.6 kg payload attaches at the gripper; at 50 s
    adaptation and data collection on; regressor updates every 25 s for I, in
    effect at 75 and 100 s; to 125 s.
    """

    name: ClassVar[str] = "baxter-exp2"
    run: RunSection = RunSection(duration_s=125.0, window_s=25.0)
    plant: BaxterPlantSection = BaxterPlantSection(payload_kg=0.6, payload_s=25.0)
    reference: RandomSinusoidSection = RandomSinusoidSection(seed=202)
    law: LawSection = dataclasses.replace(_Baxter.law, adapt_on_s=50.0)
    schedule: ScheduleSection = ScheduleSection(
        collect_on_s=50.0, first_update_s=75.0, slow_period_s=25.0, buffer_s=25.0
    )

    def windows(self):
        end, w = self.run.duration_s, self.run.window_s
        edges = np.arange(0.0, end + 1e-9, w).tolist()
        if edges[-1] < end:
            edges.append(end)
        return [[a, b] for a, b in itertools.pairwise(edges)]


# baxter-exp1/2 on the ideal plant (eq. 1): 500 Hz, the ``baxter`` network, P = 0.005,
# the updates of the first calibration (prox 1e-3, every update kept that fits the buffer
# no worse)
ON_THE_IDEAL_PLANT = {
    "run.control_hz": 500.0,
    "plant.drive": "ideal",
    "controller.network": "baxter",
    "law.P": 0.005,
    "law.modifications": "",
    "update.prox": 1e-3,
    "update.holdout": 0,
}

BaxterExp1Ideal = variant(
    BaxterExp1,
    "baxter-exp1-ideal",
    ON_THE_IDEAL_PLANT,
    "``baxter-exp1`` on the ideal plant (eq. 1) at 500 Hz with the ``baxter`` network.",
)
BaxterExp2Ideal = variant(
    BaxterExp2,
    "baxter-exp2-ideal",
    ON_THE_IDEAL_PLANT,
    "``baxter-exp2`` on the ideal plant (eq. 1) at 500 Hz with the ``baxter`` network.",
)

# The paper's method at another time-scale ratio: the regressor retrained every second on
# a sliding 5 s buffer (DMRAC-style, Joshi & Chowdhary's deep model reference adaptive
# control retrains its inner layers on a buffer as it goes)
DMRAC = {
    "schedule.first_update_s": 51.0,
    "schedule.slow_period_s": 1.0,
    "schedule.buffer_s": 5.0,
    "update.steps": 20,
}
DMRAC_DEVIATIONS = {
    "schedule.slow_period_s, schedule.buffer_s, update.steps": (
        "1 s, 5 s and 20 Adam steps, not the paper's 25 s, 25 s and this project's 100: "
        "the paper's method at a DMRAC-style time-scale ratio (a named preset of the ratio "
        "sweep's axis)"
    ),
}
BaxterExp2Dmrac = variant(
    BaxterExp2,
    "baxter-exp2-dmrac",
    DMRAC,
    "``baxter-exp2`` with the regressor retrained every 1 s on a 5 s buffer (DMRAC-style).",
)
