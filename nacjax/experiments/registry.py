"""Every scenario by name: one registration each, as MuJoCo Playground registers
environments — the config class (its defaults; a variant is its base scenario and the
values it changes, :func:`~nacjax.experiments.scenario.variant`), the protocol that runs
it and writes its results, and the ways its defaults differ from the paper."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from nacjax.experiments import compare, protocols
from nacjax.experiments.paper import (
    BAXTER_DEVIATIONS,
    DMRAC_DEVIATIONS,
    IDEAL_BAXTER_DEVIATIONS,
    PENDULUM_DEVIATIONS,
    BaxterExp1,
    BaxterExp1Ideal,
    BaxterExp2,
    BaxterExp2Dmrac,
    BaxterExp2Ideal,
    PendulumFriction,
)
from nacjax.experiments.scenario import Scenario
from nacjax.experiments.soak import SOAK_DEVIATIONS, BaxterSoak
from nacjax.experiments.tuned import (
    EXP1_TUNED_DEVIATIONS,
    EXP2_TUNED_DEVIATIONS,
    BaxterExp1Tuned,
    BaxterExp2Tuned,
)


@dataclasses.dataclass(frozen=True)
class Registration:
    """``config``: the scenario class; ``protocol(config, out, progress) ->``
    :class:`~nacjax.experiments.results.ProtocolResult`; ``deviations``: field(s) -> why
    the default is not the paper's."""

    config: type[Scenario]
    protocol: Callable
    deviations: dict


REGISTRY: dict[str, Registration] = {}


def register(config: type[Scenario], protocol: Callable, deviations: dict) -> None:
    """Make scenario ``config.name`` known to ``nacjax experiment``, sweeps and the API."""
    if config.name in REGISTRY:
        raise ValueError(f"scenario {config.name!r} is registered already")
    REGISTRY[config.name] = Registration(config, protocol, deviations)


register(PendulumFriction, protocols.pendulum_friction, PENDULUM_DEVIATIONS)
register(BaxterExp1, protocols.baxter_exp1, BAXTER_DEVIATIONS)
register(BaxterExp2, protocols.baxter_exp2, BAXTER_DEVIATIONS)
register(BaxterExp1Ideal, protocols.baxter_exp1, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Ideal, protocols.baxter_exp2, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Dmrac, protocols.baxter_exp2, {**BAXTER_DEVIATIONS, **DMRAC_DEVIATIONS})
register(BaxterSoak, protocols.baxter_soak, SOAK_DEVIATIONS)
register(BaxterExp1Tuned, protocols.baxter_exp1, EXP1_TUNED_DEVIATIONS)
register(BaxterExp2Tuned, protocols.baxter_exp2, EXP2_TUNED_DEVIATIONS)
register(
    compare.BaxterCompare,
    compare.baxter_compare,
    {**BAXTER_DEVIATIONS, **compare.COMPARE_DEVIATIONS},
)
