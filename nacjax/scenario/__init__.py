"""The scenario layer: a run declared as a config of sections, and how it becomes a
compiled program and its traced inputs.

A scenario (:class:`Scenario`) is one frozen section per concern (run, plant,
reference, controller, law, schedule, update; :mod:`nacjax.scenario.sections`); a field
is traced (a rollout input a batch can vary) or static, declared where it is defined
(:func:`~nacjax.scenario.common.traced`). :func:`program` compiles a config's rollout,
:func:`batch_inputs` stacks a batch's traced inputs, :func:`run_configs` runs configs
grouped by their static fields. Scenarios are registered by name
(:func:`register`); :func:`get_config` and :func:`run_experiment` find them. The
paper's experiments (:mod:`nacjax.experiments`) and the comparison register theirs;
training, tuning, sweeps, the realtime runner and the bench build on this layer.
"""

from nacjax.scenario.arms import Baxter
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import parse_set, with_overrides
from nacjax.scenario.program import batch_inputs, group_by_static, program, run_configs
from nacjax.scenario.registry import REGISTRY, register, registered
from nacjax.scenario.run import get_config, run_experiment
from nacjax.scenario.scenario import Scenario

__all__ = [
    "REGISTRY",
    "Baxter",
    "ConfigError",
    "Scenario",
    "batch_inputs",
    "get_config",
    "group_by_static",
    "parse_set",
    "program",
    "register",
    "registered",
    "run_configs",
    "run_experiment",
    "with_overrides",
]
