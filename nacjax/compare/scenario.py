"""The comparison's scenario, ``baxter-compare``: its ``compare`` section (which methods,
conditions and references), the Baxter it runs on, and its registration
(:func:`nacjax.scenario.registry.register`, with its protocol
:func:`nacjax.compare.run.baxter_compare`)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from nacjax.compare.conditions import CONDITIONS, UNSEEN
from nacjax.compare.grid import Rule
from nacjax.compare.methods import METHODS, Method, named
from nacjax.compare.run import baxter_compare
from nacjax.experiments.paper import BAXTER_DEVIATIONS
from nacjax.scenario.arms import Baxter, BaxterPlantSection, RandomSinusoidSection
from nacjax.scenario.common import ConfigError
from nacjax.scenario.registry import register
from nacjax.scenario.sections import LawSection, RunSection, ScheduleSection


@dataclasses.dataclass(frozen=True)
class CompareSection:
    """What the comparison runs: ``methods`` (comma-separated names of :data:`METHODS`,
    of either runner; empty: every method of one run per reference), ``ilc`` (names of
    the ILC methods, run on the repeated reference, besides any ``methods`` names;
    ``none``: none), ``conditions`` (names of :data:`CONDITIONS`; empty: all), ``unseen``
    (names of :data:`UNSEEN`, run on the held-out references only, at the tuned values;
    empty: all; ``none``: none), the
    ``train_seeds`` its tuning chooses on and the ``heldout_seeds`` it reports, and the
    tuning rule's ``tune_budget`` (batches of training rollouts per method, each
    :data:`~nacjax.compare.grid.GRID_POINTS` values × conditions × training references)
    and ``tune_sweeps`` (sweeps over a method's knobs, :class:`~nacjax.compare.grid.Rule`)."""

    section: ClassVar[str] = "compare"

    methods: str = ""
    ilc: str = "ilc-p,ilc-gradient"
    conditions: str = ""
    unseen: str = ""
    train_seeds: tuple[int, ...] = (301, 302, 303)
    heldout_seeds: tuple[int, ...] = (401, 402, 403, 404, 405)
    tune_budget: int = 12
    tune_sweeps: int = 3

    def __post_init__(self):
        if not self.train_seeds or not self.heldout_seeds:
            raise ConfigError("compare needs train_seeds and heldout_seeds")
        try:
            self.rule()
        except ValueError as exc:
            raise ConfigError(f"compare.tune_budget, tune_sweeps: {exc}") from None
        if set(self.train_seeds) & set(self.heldout_seeds):
            raise ConfigError("compare.train_seeds and heldout_seeds must not share a seed")
        self.method_list(), self.condition_list(), self.unseen_list()  # names checked

    def rule(self) -> Rule:
        """The tuning rule these settings make (the rest is :mod:`~nacjax.compare.grid`'s)."""
        return Rule(budget=int(self.tune_budget), sweeps=int(self.tune_sweeps))

    def method_list(self) -> list[Method]:
        """The methods to run: those ``methods`` names (every one-run method where it is
        empty), then the ILC methods ``ilc`` names that ``methods`` does not."""
        chosen = named(self.methods, "compare.methods") or [
            m for m in METHODS.values() if m.runner == "rollout"
        ]
        ilc = ",".join(n for n in self.ilc.split(",") if n.strip() != "none")
        extra = [m for m in named(ilc, "compare.ilc", kind="ilc") if m not in chosen]
        return [*chosen, *extra]

    def condition_list(self) -> list[str]:
        return _names(self.conditions, CONDITIONS, "compare.conditions")

    def unseen_list(self) -> list[str]:
        return (
            [] if self.unseen.strip() == "none" else _names(self.unseen, UNSEEN, "compare.unseen")
        )


def _names(text: str, registry: dict, field: str) -> list[str]:
    """The comma-separated names ``text`` gives (empty: every one of ``registry``)."""
    names = [c.strip() for c in text.split(",") if c.strip()] or list(registry)
    unknown = [c for c in names if c not in registry]
    if unknown:
        raise ConfigError(f"{field}: unknown {unknown}; choose from {list(registry)}")
    return names


@dataclasses.dataclass(frozen=True)
class BaxterCompare(Baxter):
    """The calibrated Baxter at 100 Hz for 60 s, adaptation on from the start, the
    conditions' events at 10 s, the error reported over the whole run and over its
    last 20 s window; online learning (where a method has it) collects from the start
    and updates every 20 s (in effect at 20 and 40 s)."""

    name: ClassVar[str] = "baxter-compare"
    run: RunSection = RunSection(duration_s=60.0, window_s=20.0, physics="mjx")
    plant: BaxterPlantSection = BaxterPlantSection(gap_stages=True)
    reference: RandomSinusoidSection = RandomSinusoidSection(seed=301, more_seeds=())
    law: LawSection = dataclasses.replace(Baxter.law, adapt_on_s=0.0)
    schedule: ScheduleSection = ScheduleSection(
        online_learning=False,
        collect_on_s=0.0,
        first_update_s=20.0,
        slow_period_s=20.0,
        buffer_s=20.0,
    )
    compare: CompareSection = CompareSection()

    def windows(self):
        end, w = self.run.duration_s, self.run.window_s
        return [[0.0, end], [max(0.0, end - w), end]]


COMPARE_DEVIATIONS = {
    "compare": (
        "not in the paper: its controller beside Slotine-Li (rigid-body regressor, plain "
        "and composite), Neural-Fly's covariance law on its frozen regressor, a DMRAC-style "
        "1 s retraining, the nominal arm's model and PD, under a payload, doubled friction, softer "
        "springs and a reality gap (every link's mass, centre of mass and inertia +-20 %, "
        "draw 1) that the network's training data, the models and the drive's feedforward "
        "do not know"
    ),
    "run.duration_s, schedule.slow_period_s": (
        "60 s with updates every 20 s (the paper: 125 s, every 25 s), so that every method "
        "x condition x reference x grid value runs on a CPU in minutes"
    ),
}

register(BaxterCompare, baxter_compare, {**BAXTER_DEVIATIONS, **COMPARE_DEVIATIONS})
