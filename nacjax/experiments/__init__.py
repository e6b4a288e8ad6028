"""The paper's experiments as registered scenarios: ``pendulum-friction``,
``baxter-exp1``, ``baxter-exp2`` (Baxter with the calibrated drive, 100 Hz), the same on
the ideal plant (``baxter-exp1-ideal``, ``baxter-exp2-ideal``, 500 Hz) and their tuned
versions, ``baxter-soak`` (an hour of exp2 on the ideal plant with changing payloads),
and the protocols that run them, one module each (``pendulum_friction``, ``exp1``,
``exp2``, the soak's in ``soak``; systems I and II in ``two_systems``): each measures
into a typed result, warns from it, and :mod:`~nacjax.experiments.report` turns it into
``metrics.json``, ``table.md`` and figures. The config machinery they are built from is
:mod:`nacjax.scenario`, re-exported here.

from nacjax import experiments
metrics = experiments.run_experiment("baxter-exp2", "results/baxter-exp2").metrics
cfg = experiments.get_config("baxter-exp2", {"plant.payload_kg": 1.0})
cfg.plant.payload_kg, cfg.controller.lam
"""

from nacjax.experiments import registrations as _registrations  # noqa: F401  (registers)
from nacjax.experiments.paper import (
    BaxterExp1,
    BaxterExp1Ideal,
    BaxterExp2,
    BaxterExp2Ideal,
    PendulumFriction,
)
from nacjax.experiments.soak import BaxterSoak
from nacjax.experiments.two_systems import TwoSystems, run_two_systems
from nacjax.scenario import (
    REGISTRY,
    ConfigError,
    Scenario,
    batch_inputs,
    get_config,
    group_by_static,
    parse_set,
    program,
    register,
    run_configs,
    run_experiment,
    with_overrides,
)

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
