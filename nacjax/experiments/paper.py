"""The paper's three scenarios as configs, the paper's values as defaults.

Where this plant cannot use a published value, the default differs and says
why in its deviations (``*_DEVIATIONS``, registered with the scenario in
:mod:`nacjax.experiments.registrations` and written into every ``config.json``).
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import ClassVar

import numpy as np

from nacjax import plants, references
from nacjax.scenario.arms import (
    Baxter,
    BaxterPlantSection,
    PendulumPlantSection,
    RandomSinusoidSection,
    SinusoidSection,
)
from nacjax.scenario.scenario import Scenario, variant
from nacjax.scenario.sections import (
    ControllerSection,
    LawSection,
    RunSection,
    ScheduleSection,
    UpdateSection,
)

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
class BaxterExp1(Baxter):
    """Paper, Experiment I: PD baseline against the adaptive controller, no online learning."""

    name: ClassVar[str] = "baxter-exp1"
    slow_loop: ClassVar[bool] = False


@dataclasses.dataclass(frozen=True)
class BaxterExp2(Baxter):
    """Paper, Experiment II: systems I (online learning) and II (none) with a payload.

    0-25 s â fixed; at 25 s a 0.6 kg payload attaches at the gripper; at 50 s
    adaptation and data collection on; regressor updates every 25 s for I, in
    effect at 75 and 100 s; to 125 s.
    """

    name: ClassVar[str] = "baxter-exp2"
    run: RunSection = RunSection(duration_s=125.0, window_s=25.0)
    plant: BaxterPlantSection = BaxterPlantSection(payload_kg=0.6, payload_s=25.0)
    reference: RandomSinusoidSection = RandomSinusoidSection(seed=202)
    law: LawSection = dataclasses.replace(Baxter.law, adapt_on_s=50.0)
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
