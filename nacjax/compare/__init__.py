"""The paper's controller beside its peers: methods × conditions × references.

Each method (:mod:`nacjax.compare.methods`, one registry for every kind, iterative
learning control among them) has its knobs tuned by one rule, the same budget of
training rollouts for every method (:mod:`nacjax.compare.grid`: coordinate-wise, each
knob on a line of :data:`GRID_POINTS` values grown past an edge choice until the choice
is interior), scored on training references by the median whole-run error over the
conditions (:mod:`nacjax.compare.conditions`) among the values that diverge on no
training run; the rule is written to ``rule.json`` before any run, and the held-out
runs take the default and the chosen values from the tuning's output
(:mod:`nacjax.compare.run`, :mod:`nacjax.compare.learned`), their error and effort
(:mod:`nacjax.compare.effort`) reported by :mod:`nacjax.compare.report`. Importing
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

from nacjax.compare.conditions import CONDITIONS, GAP_SEED, GAP_SIZE, UNSEEN, register_condition
from nacjax.compare.effort import command_effort
from nacjax.compare.grid import (
    GRID_POINTS,
    GRID_SPAN,
    GROWTH_CAP,
    Knob,
    Rule,
    choose_rate,
    grid,
    search,
)
from nacjax.compare.learned import ILC, ILC_BOUND, run_ilc
from nacjax.compare.methods import METHODS, Method, register_method
from nacjax.compare.report import PARTS
from nacjax.compare.run import configs, measure, run_method
from nacjax.compare.scenario import (
    COMPARE_DEVIATIONS,
    BaxterCompare,
    CompareSection,
    baxter_compare,
)

__all__ = [
    "COMPARE_DEVIATIONS",
    "CONDITIONS",
    "UNSEEN",
    "GAP_SEED",
    "GAP_SIZE",
    "GRID_POINTS",
    "GRID_SPAN",
    "GROWTH_CAP",
    "ILC",
    "ILC_BOUND",
    "METHODS",
    "PARTS",
    "BaxterCompare",
    "CompareSection",
    "Knob",
    "Method",
    "Rule",
    "baxter_compare",
    "choose_rate",
    "configs",
    "command_effort",
    "grid",
    "measure",
    "register_condition",
    "register_method",
    "run_ilc",
    "run_method",
    "search",
]
