"""Scenarios as configs: the paper's ``pendulum-friction``, ``baxter-exp1``, ``baxter-exp2``
(Baxter with the calibrated drive, 100 Hz), the same on the ideal plant
(``baxter-exp1-ideal``, ``baxter-exp2-ideal``, 500 Hz) and their tuned versions, and
``baxter-soak`` (an hour of exp2 on the ideal plant with changing payloads).

from nacjax import experiments
metrics = experiments.run_experiment("baxter-exp2", "results/baxter-exp2").metrics
cfg = experiments.get_config("baxter-exp2", {"plant.payload_kg": 1.0})
cfg.plant.payload_kg, cfg.controller.lam
"""

from nacjax.experiments.common import ConfigError
from nacjax.experiments.fields import parse_set, with_overrides
from nacjax.experiments.paper import (
    BaxterExp1,
    BaxterExp1Ideal,
    BaxterExp2,
    BaxterExp2Ideal,
    PendulumFriction,
)
from nacjax.experiments.program import batch_inputs, group_by_static, program, run_configs
from nacjax.experiments.protocols import TwoSystems, run_two_systems
from nacjax.experiments.registry import REGISTRY, register
from nacjax.experiments.run import get_config, run_experiment
from nacjax.experiments.scenario import Scenario
from nacjax.experiments.soak import BaxterSoak

__all__ = [
    "REGISTRY",
    "BaxterExp1",
    "BaxterExp1Ideal",
    "BaxterExp2",
    "BaxterExp2Ideal",
    "BaxterSoak",
    "ConfigError",
    "PendulumFriction",
    "Scenario",
    "batch_inputs",
    "get_config",
    "group_by_static",
    "parse_set",
    "program",
    "register",
    "run_configs",
    "run_experiment",
    "TwoSystems",
    "run_two_systems",
    "with_overrides",
]
