"""The paper's scenarios registered
(:func:`nacjax.scenario.registry.register`): one line each, the config class, its
protocol ``(config, out) -> ProtocolResult`` and its deviations from the paper."""

from __future__ import annotations

from nacjax.experiments.exp1 import baxter_exp1
from nacjax.experiments.exp2 import baxter_exp2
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
from nacjax.experiments.pendulum_friction import pendulum_friction
from nacjax.experiments.soak import SOAK_DEVIATIONS, BaxterSoak, baxter_soak
from nacjax.experiments.tuned import (
    EXP1_TUNED_DEVIATIONS,
    EXP2_TUNED_DEVIATIONS,
    BaxterExp1Tuned,
    BaxterExp2Tuned,
)
from nacjax.scenario.registry import register

register(PendulumFriction, pendulum_friction, PENDULUM_DEVIATIONS)
register(BaxterExp1, baxter_exp1, BAXTER_DEVIATIONS)
register(BaxterExp2, baxter_exp2, BAXTER_DEVIATIONS)
register(BaxterExp1Ideal, baxter_exp1, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Ideal, baxter_exp2, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Dmrac, baxter_exp2, {**BAXTER_DEVIATIONS, **DMRAC_DEVIATIONS})
register(BaxterSoak, baxter_soak, SOAK_DEVIATIONS)
register(BaxterExp1Tuned, baxter_exp1, EXP1_TUNED_DEVIATIONS)
register(BaxterExp2Tuned, baxter_exp2, EXP2_TUNED_DEVIATIONS)
