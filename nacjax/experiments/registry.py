"""Every scenario by name, with the ways its defaults differ from the paper."""

from nacjax.experiments.paper import PAPER_DEVIATIONS, PAPER_SCENARIOS
from nacjax.experiments.soak import SOAK_DEVIATIONS, BaxterSoak

SCENARIOS = {**PAPER_SCENARIOS, BaxterSoak.name: BaxterSoak}
DEVIATIONS = {**PAPER_DEVIATIONS, BaxterSoak.name: SOAK_DEVIATIONS}
