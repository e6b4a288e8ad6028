"""Every scenario by name, with the ways its defaults differ from the paper."""

from nacjax.experiments.paper import PAPER_DEVIATIONS, PAPER_SCENARIOS
from nacjax.experiments.soak import SOAK_DEVIATIONS, BaxterSoak
from nacjax.experiments.tuned import TUNED_DEVIATIONS, TUNED_SCENARIOS

SCENARIOS = {**PAPER_SCENARIOS, BaxterSoak.name: BaxterSoak, **TUNED_SCENARIOS}
DEVIATIONS = {**PAPER_DEVIATIONS, BaxterSoak.name: SOAK_DEVIATIONS, **TUNED_DEVIATIONS}
