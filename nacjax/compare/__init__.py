"""The paper's controller beside its peers: methods × conditions × references.

Each method (:mod:`nacjax.compare.methods`, one registry for every kind, iterative
learning control among them) gets the same budget: its rate on a grid of
:data:`GRID_POINTS` values (its default among them, :mod:`nacjax.compare.grid`), chosen
on training references by the median total error over the conditions
(:mod:`nacjax.compare.conditions`) among the rates that diverge on no training run,
then judged with the default and the chosen rate on held-out references
(:mod:`nacjax.compare.run`); :mod:`nacjax.compare.report` writes the tables. Importing
the package registers the scenario ``baxter-compare``.

A method or a condition of one's own is one call in one module::

    from nacjax import compare
    compare.register_method(compare.Method(
        "paper-sigma", "the paper's law with a leak",
        {"law.modifications": "normalised,sigma", "law.sigma": 0.01},
        rate="law.P"))
    compare.register_condition("springs-30", {"plant.stiffness_scale": 0.7})

after which ``nacjax compare --plugin MODULE --methods paper-sigma,pd`` runs it beside
the others (``docs/compare.md``).
"""

from nacjax.compare.conditions import CONDITIONS, GAP_SEED, GAP_SIZE, register_condition
from nacjax.compare.grid import GRID_POINTS, GRID_SHIFTS, GRID_SPAN, choose_rate, grid
from nacjax.compare.methods import METHODS, Method, register_method
from nacjax.compare.report import PARTS
from nacjax.compare.run import ILC, ILC_BOUND, configs, measure, run_ilc, run_method
from nacjax.compare.scenario import (
    COMPARE_DEVIATIONS,
    BaxterCompare,
    CompareSection,
    baxter_compare,
)

__all__ = [
    "COMPARE_DEVIATIONS",
    "CONDITIONS",
    "GAP_SEED",
    "GAP_SIZE",
    "GRID_POINTS",
    "GRID_SHIFTS",
    "GRID_SPAN",
    "ILC",
    "ILC_BOUND",
    "METHODS",
    "PARTS",
    "BaxterCompare",
    "CompareSection",
    "Method",
    "baxter_compare",
    "choose_rate",
    "configs",
    "grid",
    "measure",
    "register_condition",
    "register_method",
    "run_ilc",
    "run_method",
]
