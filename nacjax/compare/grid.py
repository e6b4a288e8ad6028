"""Each method's tuning: its knobs (:class:`Knob`), the rule that tunes them
(:class:`Rule`, written into the comparison's folder before any held-out run) and the
search itself (:func:`search`), which sees only the scores of training rollouts.

The rule: the knobs are searched one at a time (coordinate-wise), each on a line of
:data:`GRID_POINTS` values around the current best (log-spaced for a log knob: a first
line of ×:data:`GRID_SPAN`), the other knobs at their current best. A value is eligible
where none of its training runs diverged; the choice is the eligible value with the
lowest median whole-run training error over the conditions and training references
(scores within :data:`TIE` of the lowest tied, the tied value nearest the line's centre
chosen: a flat knob stays put). A value also keeps a **gain margin**: it is not eligible
where a value on its line within a factor :data:`MARGIN` of it on the knob's unsafe side
ran away (a diverged run, or a score above :data:`RUNAWAY` times the line's lowest), so
that the choice is not the last value before a cliff that another reference falls off.
Where the choice is the line's smallest or largest value, the line grows that way by
:data:`GRID_POINTS` more values (where none is eligible, toward the knob's safe side),
at most :data:`GROWTH_CAP` times per visit; a choice still at an edge then is a failure
of the rule, reported as such. After each sweep over the knobs, the step of every knob
whose choice was interior is halved (in log for a log knob), for ``sweeps`` sweeps, all
within ``budget`` batches of :data:`GRID_POINTS` × conditions × training references
rollouts: the same for every method (one with fewer knobs stops earlier)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from nacjax import storage
from nacjax.progress import say

GRID_POINTS = 5  # values per batch: the width of every tuning batch (one compiled shape)
GRID_SPAN = 100.0  # a log knob's first line spans ×GRID_SPAN around its default
GROWTH_CAP = 4  # batches a knob's line may grow by at one visit before the rule fails
# scores within this fraction of the lowest on a line are tied: the tied value nearest
# the line's centre (the knob's current best) is chosen
TIE = 1e-3
# the gain margin (a factor, 6 dB): a value within MARGIN of one that ran away on the
# knob's unsafe side is not eligible; a value ran away where one of its training runs
# diverged or its score is above RUNAWAY times the line's lowest
MARGIN = 2.0
RUNAWAY = 1.5
SELECTION = (
    "the eligible value (no diverged training run, and no value within a factor `margin` "
    "of it on the knob's unsafe side that ran away: a diverged run or a score above "
    "`runaway` times the line's lowest) with the lowest median whole-run "
    "training error (Frobenius norm) over the conditions and training references; "
    "values within `tie` (relative) of the lowest are tied, and the tied value nearest "
    "the line's centre (the knob's current best) is chosen"
)


@dataclasses.dataclass(frozen=True)
class Knob:
    """One tuned field of a method.

    Attributes:
      field: the config field path it sets (an ILC method's learning gain: ``ilc.gain``).
      default: the hand-set value the search starts from (``None``: the scenario's, after
        the method's overrides).
      log: searched on a log scale (the value's factor between neighbours); otherwise
        linearly (``step`` between neighbours).
      step: a log knob's factor between neighbours (``None``: the rule's,
        ``GRID_SPAN ** (1 / (GRID_POINTS - 1))``); a linear knob's difference (required).
      safe: where every value of a line diverges, the line grows this way (``-1``: to
        smaller values, as an adaptation gain; ``+1``: larger, as a noise covariance).
    """

    field: str
    default: float | None = None
    log: bool = True
    step: float | None = None
    safe: int = -1

    def __post_init__(self):
        if not self.log and self.step is None:
            raise ValueError(f"{self.field}: a linear knob needs its step")
        if self.safe not in (-1, 1):
            raise ValueError(f"{self.field}: safe is -1 or +1, got {self.safe}")

    def first_step(self) -> float:
        if self.step is not None:
            return float(self.step)
        return GRID_SPAN ** (1 / (GRID_POINTS - 1))

    def offset(self, value: float, step: float, k: float) -> float:
        """``value`` moved by ``k`` steps."""
        return float(value * step**k) if self.log else float(value + k * step)

    def finer(self, step: float) -> float:
        """The step halved (its log, for a log knob)."""
        return float(math.sqrt(step)) if self.log else step / 2

    def describe(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Rule:
    """The tuning rule as data (``rule.json``): batch width, first span, growth cap,
    sweeps and the budget in batches; :meth:`as_dict` adds the selection in words."""

    points: int = GRID_POINTS
    span: float = GRID_SPAN
    growth_cap: int = GROWTH_CAP
    sweeps: int = 3
    budget: int = 12
    tie: float = TIE
    margin: float = MARGIN
    runaway: float = RUNAWAY

    def __post_init__(self):
        if self.points < 3 or self.points % 2 == 0:
            raise ValueError(f"tuning lines need an odd number >= 3 of points, got {self.points}")
        if self.budget < 1 or self.sweeps < 1 or self.growth_cap < 0:
            raise ValueError("the tuning budget and sweeps are >= 1, the growth cap >= 0")
        if not (self.margin >= 1 and self.runaway > 1):
            raise ValueError("the gain margin is >= 1 and the runaway factor > 1")

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "selection": SELECTION}


def grid(base: float, knob: Knob | None = None, step: float | None = None) -> list[float]:
    """:data:`GRID_POINTS` values centred on ``base`` (the middle one), ``step`` apart
    (default: the knob's first step; a log knob's first line spans ×:data:`GRID_SPAN`)."""
    knob = Knob("rate") if knob is None else knob
    step = knob.first_step() if step is None else step
    half = (GRID_POINTS - 1) // 2
    return [knob.offset(base, step, k) for k in range(-half, half + 1)]


def extension(line: dict, knob: Knob, step: float, direction: int) -> list[float]:
    """:data:`GRID_POINTS` values beyond ``line``'s edge on the ``direction`` side."""
    edge = max(line) if direction > 0 else min(line)
    return [knob.offset(edge, step, direction * k) for k in range(1, GRID_POINTS + 1)]


def _median(xs):
    xs = [x for x in xs if np.isfinite(x)]
    return float(np.median(xs)) if xs else math.nan


def score(runs) -> tuple[float, int]:
    """``(median error of the runs that did not diverge, how many diverged)`` of a
    value's ``(error, diverged)`` training runs."""
    return _median([e for e, gone in runs if not gone]), int(sum(bool(g) for _, g in runs))


def ran_away(line: dict, runaway: float) -> set:
    """The values of ``line`` (value -> ``(score, diverged)``) that ran away: a diverged
    run, no finite score, or a score above ``runaway`` times the lowest finite one."""
    finite = [s for s, _ in line.values() if np.isfinite(s)]
    lowest = min(finite) if finite else math.inf
    return {
        v for v, (s, gone) in line.items() if gone or not np.isfinite(s) or s > runaway * lowest
    }


def within_margin(v: float, bad: set, margin: float, safe: int) -> bool:
    """Whether a value of ``bad`` lies within a factor ``margin`` of ``v`` on the unsafe
    side (above ``v`` for ``safe = -1``, below for ``+1``)."""
    if safe < 0:
        return any(v < b <= v * margin for b in bad)
    return any(v / margin <= b < v for b in bad)


def pick(
    line: dict,
    centre: float | None = None,
    tie: float = 0.0,
    log: bool = True,
    margin: float = 1.0,
    runaway: float = math.inf,
    safe: int = -1,
):
    """``(choice, where)`` on ``line`` (value -> ``(score, diverged)``): among the eligible
    values whose score is within ``tie`` (relative) of the lowest, the one nearest
    ``centre`` (in log for a ``log`` knob; ``None``: the lowest's own), and
    ``'interior'``, ``'low'`` or ``'high'`` (the line's edge it sits on); ``(None,
    'none')`` where no value is eligible. A difference below ``tie`` is not one: a knob
    whose score is flat past the centre stays where it is instead of walking off.
    Eligible: no diverged run, and (a ``log`` knob) no value that ran away
    (:func:`ran_away`) within a factor ``margin`` on the ``safe`` side's opposite."""
    bad = ran_away(line, runaway) if log and margin > 1 else set()
    ok = {
        v: s
        for v, (s, gone) in line.items()
        if not gone and np.isfinite(s) and not within_margin(v, bad, margin, safe)
    }
    if not ok:
        return None, "none"
    lowest = min(sorted(ok), key=ok.get)
    centre = lowest if centre is None else centre

    def distance(v):
        return abs(math.log(v / centre)) if log else abs(v - centre)

    tied = [v for v, x in ok.items() if x <= ok[lowest] + tie * abs(ok[lowest])]
    chosen = min(sorted(tied), key=lambda v: (distance(v), ok[v]))
    where = "low" if chosen == min(line) else "high" if chosen == max(line) else "interior"
    return chosen, where


def choose_rate(values: list, runs: dict) -> tuple:
    """``(chosen, scores, diverged)`` on one line: :func:`pick` over ``values`` with
    ``runs[v]`` its ``(error, diverged)`` pairs; the middle value where none is eligible."""
    line = {v: score(runs[v]) for v in values}
    chosen, _ = pick(line)
    chosen = values[len(values) // 2] if chosen is None else chosen
    return chosen, {v: s for v, (s, _) in line.items()}, {v: g for v, (_, g) in line.items()}


def _visit(knob, best, step, evaluate, rule, left, sweep, log):
    """One knob's line around ``best[knob.field]``, grown at its edge: ``(value, status,
    batches)``; ``evaluate(points)`` scores one batch of points (field -> value)."""
    values, line, used = grid(best[knob.field], knob, step), {}, 0
    while True:
        results = evaluate([{**best, knob.field: v} for v in values])
        used += 1
        line.update(zip(values, results, strict=True))
        log.append(
            {
                "sweep": sweep,
                "knob": knob.field,
                "values": values,
                "scores": [s for s, _ in results],
                "diverged": [g for _, g in results],
            }
        )
        chosen, where = pick(
            line, best[knob.field], rule.tie, knob.log, rule.margin, rule.runaway, knob.safe
        )
        if where == "interior":
            return chosen, "interior", used
        if used > rule.growth_cap or used >= left:
            reason = "growth cap" if used > rule.growth_cap else "budget"
            status = f"{'no eligible value' if chosen is None else 'at the edge'} ({reason})"
            return (best[knob.field] if chosen is None else chosen), status, used
        direction = knob.safe if chosen is None else (-1 if where == "low" else 1)
        values = extension(line, knob, step, direction)


def search(knobs, evaluate: Callable, rule: Rule = Rule()) -> dict:
    """The rule's coordinate-wise search over ``knobs`` from their defaults (``default``
    of each must be set), ``evaluate(points) -> [(score, diverged), …]`` scoring one
    batch of :data:`GRID_POINTS` points. Returns (JSON-able) the chosen values, each
    knob's status at its last visit (``'interior'`` or why not), whether the rule held
    (every knob interior), the batches used and every batch's values and scores."""
    best = {k.field: float(k.default) for k in knobs}
    steps = {k.field: k.first_step() for k in knobs}
    status: dict[str, str] = {}
    batches: list[dict] = []
    used = 0
    for sweep in range(rule.sweeps):
        for knob in knobs:
            if used >= rule.budget:
                break
            value, status[knob.field], n = _visit(
                knob, best, steps[knob.field], evaluate, rule, rule.budget - used, sweep, batches
            )
            best[knob.field], used = value, used + n
        for knob in knobs:
            if status.get(knob.field) == "interior":
                steps[knob.field] = knob.finer(steps[knob.field])
    for knob in knobs:  # a knob the budget never reached
        status.setdefault(knob.field, "not searched (budget)")
    failed = {f: s for f, s in status.items() if s != "interior"}
    return {
        "default": {k.field: float(k.default) for k in knobs},
        "chosen": best,
        "status": status,
        "holds": not failed,
        "failed": failed,
        "batches_used": used,
        "batches": batches,
    }


def tune(name: str, knobs, evaluate, rule: Rule) -> dict:
    """Method ``name``'s tuning by ``rule`` (:func:`search`) over its ``knobs``;
    ``evaluate(points)`` gives each point's training runs ``[(error, diverged), …]``."""
    if not knobs:
        return {
            "default": {},
            "chosen": {},
            "status": {},
            "holds": True,
            "failed": {},
            "batches_used": 0,
            "batches": [],
        }
    result = search(knobs, lambda points: [score(r) for r in evaluate(points)], rule)
    for f, why in result["failed"].items():
        say(f"{name}: the rule failed for {f}: {why}")
    return result


def tuned_values(tuning: dict, out: Path | None, name: str) -> dict:
    """The tuning written to ``out/parts/NAME.tuning.json`` (``None``: kept as JSON text)
    and read back: the held-out runs take their values from there alone."""
    text = json.dumps(tuning, default=float)
    if out is None:
        return json.loads(text)
    path = Path(out) / "parts" / f"{name}.tuning.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    storage.write_json(path, json.loads(text))
    return json.loads(path.read_text())
