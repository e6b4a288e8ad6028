"""The paper's scenarios registered
(:func:`nacjax.scenario.registry.register`): one line each, the config class, its
protocol and its deviations from the paper."""

from __future__ import annotations

from nacjax.experiments import protocols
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
from nacjax.experiments.soak import SOAK_DEVIATIONS, BaxterSoak
from nacjax.experiments.tuned import (
    EXP1_TUNED_DEVIATIONS,
    EXP2_TUNED_DEVIATIONS,
    BaxterExp1Tuned,
    BaxterExp2Tuned,
)
from nacjax.scenario.registry import register

register(PendulumFriction, protocols.pendulum_friction, PENDULUM_DEVIATIONS)
register(BaxterExp1, protocols.baxter_exp1, BAXTER_DEVIATIONS)
register(BaxterExp2, protocols.baxter_exp2, BAXTER_DEVIATIONS)
register(BaxterExp1Ideal, protocols.baxter_exp1, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Ideal, protocols.baxter_exp2, IDEAL_BAXTER_DEVIATIONS)
register(BaxterExp2Dmrac, protocols.baxter_exp2, {**BAXTER_DEVIATIONS, **DMRAC_DEVIATIONS})
register(BaxterSoak, protocols.baxter_soak, SOAK_DEVIATIONS)
register(BaxterExp1Tuned, protocols.baxter_exp1, EXP1_TUNED_DEVIATIONS)
register(BaxterExp2Tuned, protocols.baxter_exp2, EXP2_TUNED_DEVIATIONS)
