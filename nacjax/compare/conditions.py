"""The comparison's conditions: traced field values of the plant (a payload, friction
doubled mid-run, softer springs, a reality gap), so that every condition and reference
of one method and grid value run in one compiled program. A condition of one's own is
one :func:`register_condition` call, made of :mod:`nacjax.scenario.randomize`'s fields.
The **unseen** conditions (:data:`UNSEEN`) are run on the held-out references only, at
the values the tuning chose on the others: no tuning or training saw them."""

from __future__ import annotations

from nacjax.scenario import randomize

# the reality gap's draw (plants.inertial.draw_gap): ±20 % on every link's mass, centre
# of mass coordinates and inertia
GAP_SIZE, GAP_SEED = 0.2, 1

CONDITIONS: dict[str, dict] = {}
UNSEEN: dict[str, dict] = {}  # held-out only (compare.unseen)


def register_condition(name: str, fields: dict, unseen: bool = False) -> None:
    """Make condition ``name`` known to the comparison (``compare.conditions`` names
    it, or ``compare.unseen`` where ``unseen``): ``fields`` maps traced field paths of
    the plant to their values."""
    if name in CONDITIONS or name in UNSEEN:
        raise ValueError(f"condition {name!r} is registered already")
    (UNSEEN if unseen else CONDITIONS)[name] = dict(fields)


# payloads at the gripper from 10 s, the joint friction (damping and losses) doubled at
# 10 s, every spring 15 % softer, the reality gap
for _name, _fields in (
    ("nominal", {}),
    ("payload-0.6", randomize.payload(0.6, 10.0)),
    ("payload-1.5", randomize.payload(1.5, 10.0)),
    ("friction-x2", randomize.friction(2.0, 10.0)),
    ("springs-15", randomize.springs(0.85)),
    ("gap", randomize.gap(GAP_SIZE, GAP_SEED)),
):
    register_condition(_name, _fields)

# unseen: another draw of the reality gap, and a payload above the largest tuned on
# (Baxter's rated payload is 2.2 kg)
UNSEEN_GAP_SEED = 7
register_condition("gap-7", randomize.gap(GAP_SIZE, UNSEEN_GAP_SEED), unseen=True)
register_condition("payload-2.0", randomize.payload(2.0, 10.0), unseen=True)
