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

import numpy as np

from nacjax import plants, references
from nacjax.experiments.common import check_positive, traced
from nacjax.experiments.scenario import Scenario

PAPER_LAMBDA = (3.0, 6.0, 3.0, 20.0, 10.0, 10.0, 10.0)
PAPER_KS = (0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01)

# The scenarios on the ideal plant (eq. 1, the command on the spring at once):
# baxter-exp1-ideal, baxter-exp2-ideal and the tuned ones
IDEAL_BAXTER_DEVIATIONS = {
    "drive": (
        "ideal: the paper's eq. 1, the motor position command on the spring at once "
        "(no servo, no joint friction beyond the MJCF's damping). On this plant the PD "
        "baseline is 5-26x better than on the real arm (README)."
    ),
    "control_hz": (
        "500, not the paper's 100: with the URDF's link inertias the velocity feedback "
        "of the paper's gains (K2 = 0.1, K_s s) is unstable under a 100 Hz zero-order "
        "hold on e0, e1, w0, w1, w2 (per-sample gain K2 k_p dt / I_ii > 2; measured, "
        "README 'Known traps'); at 500 Hz the same gains are stable. Error norms still "
        "use the samples at 100 Hz (metric_hz), as the paper's table; the buffer "
        "records at 100 Hz (buffer_hz)."
    ),
    "k": (
        "0, not the paper's 5: a switching term of 5 rad (the joint ranges are 3-6 rad) "
        "saturates every command; set k and phi to study it."
    ),
    "switching": "saturation (boundary layer phi), so that k > 0 does not chatter",
    "P": (
        "0.005, not the paper's 0.05: P scales with the network's output size, which "
        "differs from the paper's. Measured on baxter-exp2-ideal (--set P=0.05): with "
        "P = 0.05 turning adaptation on raises the [50,75] s Frobenius error from 14.5 "
        "to 17.7 rad and online learning makes it worse still; with 0.005 it falls to 9.3."
    ),
    "learning_rate, update_steps": "3e-4 and 100 Adam steps per update (the paper's are not given)",
}

# baxter-exp1 and baxter-exp2: the arm with the drive calibrated on the paper's PD
# baseline, at the paper's 100 Hz with the paper's gains
BAXTER_DEVIATIONS = {
    "drive": (
        "rethink: a motor servo (time constant) with gravity compensation and joint "
        "viscous friction between the command and the spring (nacjax/plants/drive.py), "
        "the parameters fitted to the paper's PD column only (assets/baxter_drive.json, "
        "benchmarks/calibrate_baxter.py); the adaptive controller played no part in it."
    ),
    "network": (
        "baxter-rethink: the paper's network and recipe (30 sinusoids x 2500 set-points "
        "at 100 Hz, spline acceleration, Adam 1e-3, batch 256), trained on this plant; "
        "100 epochs, not 5 (README, Offline training)"
    ),
    "k": IDEAL_BAXTER_DEVIATIONS["k"],
    "P": (
        "1e-4, not the paper's 0.05: on this plant the paper's P makes baxter-exp1 diverge "
        "(mean l2 926-949 % above PD, l-inf up to 2.4 rad), and every P >= 1e-3 is 5-9x "
        "worse than PD; 1e-4 is the largest tried with bounded errors (results/baxter-exp1-oracle/, "
        "python benchmarks/oracle_exp1.py --P 1e-6 1e-4 1e-3 5e-3 5e-2)"
    ),
    "switching": IDEAL_BAXTER_DEVIATIONS["switching"],
    "learning_rate, update_steps": IDEAL_BAXTER_DEVIATIONS["learning_rate, update_steps"],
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

    0-5 s trained network, â fixed; at ``friction_switch_s`` the friction changes
    from viscous + Coulomb to Stribeck; at ``adapt_on_s`` adaptation and data
    collection start; from ``first_update_s`` a regressor update every
    ``slow_period_s`` (taking effect ``latency_s`` later: 21.5, 27.5, 33.5 s …).
    """

    name: ClassVar[str] = "pendulum-friction"
    duration_s: float = 45.0
    network: str = "pendulum"
    lam: tuple[float, ...] = (5.0,)
    ks: tuple[float, ...] = (0.05,)
    P: float = 0.01
    adapt_on_s: float = 15.0
    collect_on_s: float = 15.0
    first_update_s: float = 21.0
    slow_period_s: float = 6.0
    latency_s: float = 0.5
    buffer_s: float = 6.0
    update_steps: int = 200
    learning_rate: float = 3e-4
    prox: float = 0.0
    amplitude: float = traced(0.5)
    frequency_hz: float = traced(0.25)
    initial_error: float = traced(0.25)
    friction_switch_s: float = traced(5.0)
    viscous_before: float = traced(0.02)
    coulomb_before: float = traced(0.02)
    viscous_after: float = traced(0.3)
    coulomb_after: float = traced(0.4)
    static_after: float = traced(1.0)
    stribeck_velocity: float = traced(0.1)
    window_s: float = 6.0

    def validate(self):
        super().validate()
        check_positive(self, "amplitude", "frequency_hz", "stribeck_velocity", "window_s")
        check_positive(
            self,
            "viscous_before",
            "coulomb_before",
            "viscous_after",
            "coulomb_after",
            allow_zero=True,
        )
        if self.static_after < self.coulomb_after:
            from nacjax.experiments.common import ConfigError

            raise ConfigError(f"{self.name}: static_after must be >= coulomb_after")

    def make_plant(self):
        return plants.pendulum(control_dt=1.0 / self.control_hz)

    def reference(self, plant):
        return references.sinusoids([self.amplitude], [self.frequency_hz])

    def initial_position(self, plant, reference):
        return reference(0.0).q + self.initial_error

    def variation(self, plant):
        return plants.nominal(
            plant,
            friction_before=plants.viscous_coulomb(1, self.viscous_before, self.coulomb_before),
            friction_after=plants.stribeck(
                1,
                self.viscous_after,
                self.coulomb_after,
                self.static_after,
                self.stribeck_velocity,
            ),
            friction_switch_time=self.friction_switch_s,
            noise_std_q=self.noise_q,
            noise_std_qd=self.noise_qd,
        )

    def windows(self):
        """[2 s, friction switch, adaptation on, first update, then every ``window_s``]."""
        edges = [2.0, self.friction_switch_s, self.adapt_on_s, self.first_update_s]
        t = self.first_update_s + self.window_s
        while t < self.duration_s - 1e-9:
            edges.append(t)
            t += self.window_s
        edges.append(self.duration_s)
        edges = sorted({e for e in edges if 0 <= e <= self.duration_s})
        return [[a, b] for a, b in itertools.pairwise(edges)]


@dataclasses.dataclass(frozen=True)
class _Baxter(Scenario):
    """Baxter's left arm; ``drive`` is ``'rethink'`` (calibrated) or ``'ideal'`` (eq. 1)."""

    drive: str = "rethink"
    control_hz: float = 100.0
    network: str = "baxter-rethink"
    lam: tuple[float, ...] = PAPER_LAMBDA
    ks: tuple[float, ...] = PAPER_KS
    k: float = 0.0
    P: float = 1e-4
    learning_rate: float = 3e-4
    update_steps: int = 100
    ref_seed: int = traced(101)
    ref_fill: float = 0.4
    ref_freq_min_hz: float = 0.1
    ref_freq_max_hz: float = 0.25
    payload_kg: float = traced(0.0)
    payload_s: float = traced(math.inf)

    def validate(self):
        super().validate()
        if self.drive not in ("rethink", "ideal"):
            from nacjax.experiments.common import ConfigError

            raise ConfigError(
                f"{self.name}: drive must be 'rethink' or 'ideal', got {self.drive!r}"
            )
        check_positive(self, "ref_fill", "ref_freq_min_hz", "ref_freq_max_hz")
        check_positive(self, "payload_kg", allow_zero=True)
        check_positive(self, "payload_s", allow_zero=True, allow_inf=True)

    def make_plant(self):
        return plants.baxter(control_dt=1.0 / self.control_hz, drive=self.drive)

    def reference(self, plant):
        return references.random_sinusoids(
            self.ref_seed,
            np.asarray(plant.joint_range),
            freq_range=(self.ref_freq_min_hz, self.ref_freq_max_hz),
            fill=self.ref_fill,
        )

    def variation(self, plant):
        return plants.nominal(
            plant,
            payload_mass=self.payload_kg,
            payload_time=self.payload_s,
            noise_std_q=self.noise_q,
            noise_std_qd=self.noise_qd,
        )


@dataclasses.dataclass(frozen=True)
class BaxterExp1(_Baxter):
    """Paper, Experiment I: PD baseline against the adaptive controller, no online learning."""

    name: ClassVar[str] = "baxter-exp1"
    learning: ClassVar[bool] = False
    duration_s: float = 25.0


@dataclasses.dataclass(frozen=True)
class BaxterExp2(_Baxter):
    """Paper, Experiment II: systems I (online learning) and II (none) with a payload.

    0-25 s â fixed; at 25 s a 0.6 kg payload attaches at the gripper; at 50 s
    adaptation and data collection on; regressor updates every 25 s for I, in
    effect at 75 and 100 s; to 125 s.
    """

    name: ClassVar[str] = "baxter-exp2"
    duration_s: float = 125.0
    ref_seed: int = 202
    payload_kg: float = 0.6
    payload_s: float = 25.0
    adapt_on_s: float = 50.0
    collect_on_s: float = 50.0
    first_update_s: float = 75.0
    slow_period_s: float = 25.0
    buffer_s: float = 25.0
    window_s: float = 25.0

    def validate(self):
        super().validate()
        check_positive(self, "window_s")

    def windows(self):
        edges = np.arange(0.0, self.duration_s + 1e-9, self.window_s).tolist()
        if edges[-1] < self.duration_s:
            edges.append(self.duration_s)
        return [[a, b] for a, b in itertools.pairwise(edges)]


@dataclasses.dataclass(frozen=True)
class _IdealPlant:
    """The fields that put a Baxter scenario on the ideal plant (eq. 1): 500 Hz, the
    ``baxter`` network, P = 0.005 (listed first among the bases, so they win)."""

    drive: str = "ideal"
    control_hz: float = 500.0
    network: str = "baxter"
    P: float = 0.005


@dataclasses.dataclass(frozen=True)
class BaxterExp1Ideal(_IdealPlant, BaxterExp1):
    """``baxter-exp1`` on the ideal plant (eq. 1) at 500 Hz with the ``baxter`` network."""

    name: ClassVar[str] = "baxter-exp1-ideal"


@dataclasses.dataclass(frozen=True)
class BaxterExp2Ideal(_IdealPlant, BaxterExp2):
    """``baxter-exp2`` on the ideal plant (eq. 1) at 500 Hz with the ``baxter`` network."""

    name: ClassVar[str] = "baxter-exp2-ideal"
