"""The paper's controller beside its peers: methods × conditions × references.

A **method** is a controller and its law as field values on a scenario (the paper's
controller in either form, with or without online learning, Slotine-Li with the
rigid-body regressor, its composite law, Neural-Fly's covariance law on the paper's
frozen regressor, the exact model, PD), with the one rate its tuning grid varies. A
**condition** is traced field values of the plant (a payload, friction doubled
mid-run, softer springs, a reality gap), so every condition and reference of one method
and grid value run in one compiled program. Each method gets the same budget: its
rate on a grid of :data:`GRID_POINTS` values (its default among them), chosen on
training references by the median total error over conditions among the rates that
diverge on no training run, then judged with the default and the chosen rate on
held-out references.

A method of one's own is one :func:`register_method` call in one module::

    from nacjax.experiments import compare
    compare.register_method(compare.Method(
        "paper-sigma", "the paper's law with a leak",
        {"law.modifications": "normalised,sigma", "law.sigma": 0.01},
        rate="law.P"))

after which ``nacjax experiment baxter-compare --set compare.methods=paper-sigma,pd``
runs it beside the others (``docs/compare.md``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import ilc, networks, storage
from nacjax.metrics import window_frobenius
from nacjax.scenario.arms import Baxter, BaxterPlantSection, RandomSinusoidSection
from nacjax.scenario.common import ConfigError, diverged
from nacjax.scenario.fields import get, with_overrides
from nacjax.scenario.program import batch_inputs, program
from nacjax.scenario.results import ProtocolResult
from nacjax.scenario.sections import LawSection, RunSection, ScheduleSection

GRID_POINTS = 5  # the tuning budget: values of each method's rate
GRID_SPAN = 100.0  # the grid spans default / sqrt(span) … default · sqrt(span), log-spaced
# where every value diverges on a training run, the grid moves down by GRID_SPAN (a
# smaller adaptation gain), at most this many times
GRID_SHIFTS = 2
# the reality gap's draw (plants.inertial.draw_gap): ±20 % on every link's mass, centre
# of mass coordinates and inertia
GAP_SIZE, GAP_SEED = 0.2, 1


@dataclasses.dataclass(frozen=True)
class Method:
    """A method of the comparison.

    Attributes:
      name: its row in the tables.
      about: one line on what it is.
      overrides: field path -> value, on the comparison's scenario.
      rate: the field its tuning grid varies (``None``: nothing to tune, as PD's gains,
        which are the paper's for every method).
      default: the rate's hand-set value (``None``: the scenario's, after the overrides).
      network_for: the comparison's own network this method's was trained from (its
        ``controller.network`` then names a network of that arm); on another, the
        method is left out, and the table says so. ``None``: every arm.
    """

    name: str
    about: str
    overrides: dict
    rate: str | None = None
    default: float | None = None
    network_for: str | None = None

    def applies(self, config) -> bool:
        """Whether this method runs on ``config``'s arm."""
        return self.network_for is None or config.controller.network == self.network_for


METHODS: dict[str, Method] = {}


def register_method(method: Method) -> None:
    """Make ``method`` known to the comparison (``compare.methods`` names it)."""
    if method.name in METHODS:
        raise ValueError(f"method {method.name!r} is registered already")
    METHODS[method.name] = method


for _m in (
    Method("pd", "the paper's PD baseline (eq. 4)", {"controller.kind": "pd"}),
    Method("paper", "the paper's controller (eq. 6-7), â adapted, Y fixed", {}, "law.P"),
    Method(
        "paper-online",
        "the paper's controller with its online backpropagation (every 20 s)",
        {"schedule.online_learning": True},
        "law.P",
    ),
    Method(
        "paper-desired",
        "the paper's controller, Y along the reference (desired compensation)",
        {"controller.form": "desired"},
        "law.P",
    ),
    Method(
        "paper-closed-loop",
        "the paper's controller with its regressor trained through the closed loop "
        "(nacjax train-closed-loop)",
        {"controller.network": "baxter-rethink-closed-loop"},
        "law.P",
        network_for="baxter-rethink",
    ),
    Method(
        "dmrac",
        "the paper's controller, its regressor retrained every 1 s on a 5 s buffer",
        {
            "schedule.online_learning": True,
            "schedule.first_update_s": 5.0,
            "schedule.slow_period_s": 1.0,
            "schedule.buffer_s": 5.0,
            "update.steps": 20,
        },
        "law.P",
    ),
    Method(
        "slotine-li",
        "Slotine-Li: the rigid-body regressor's 10 parameters per link adapted",
        {"controller.network": networks.RIGID_BODY, "law.modifications": ""},
        "law.P",
        default=1e4,
    ),
    Method(
        "slotine-li-composite",
        "Slotine-Li's composite law (tracking and prediction error)",
        {"controller.network": networks.RIGID_BODY, "law.modifications": "composite"},
        "law.P",
        default=1e4,
    ),
    Method(
        "neural-fly",
        "Neural-Fly's covariance law on the paper's regressor, frozen",
        {"law.base": "covariance", "law.modifications": "", "law.R": 1e-2},
        "law.P",
        default=1e-3,
    ),
    Method(
        "exact",
        "the nominal arm's exact command (the bound where the arm is nominal), its scale adapted",
        {"controller.network": networks.EXACT},
        "law.P",
    ),
):
    register_method(_m)

# ---- iterative learning control: the reference repeated ------------------------------

ILC_TRIALS = 8  # trials of one window (run.window_s) each: the reference's start, from rest
ILC_LEAD = 5  # ticks of lead in the P-type update (the servo's lag, 0.06-0.6 s)
ILC_Q_HZ = 2.0  # the Q-filter's cut-off (the references reach 0.25 Hz)
ILC_EPS = 0.1  # the probe's scale on the reversed error


@dataclasses.dataclass(frozen=True)
class ILCMethod:
    """An iterative learning control method: ``kind`` ``'p-type'`` (``u ← Q(u − L
    e(· + δ))``, ``L`` = ``gain``) or ``'gradient'`` (``u ← u − γ ‖e‖² / ‖Gᵀe‖² Gᵀe``, ``γ``
    = ``gain``, ``Gᵀ e`` by one time-reversed probe trial: exact for a symmetric ``G``);
    its gain on the same grid as every method's rate."""

    name: str
    about: str
    kind: str
    gain: float


ILC_METHODS = {
    m.name: m
    for m in (
        ILCMethod("ilc-p", "P-type ILC with a zero-phase Q-filter on PD", "p-type", 0.3),
        ILCMethod("ilc-gradient", "gradient ILC by time reversal on PD", "gradient", 0.3),
    )
}


# payloads at the gripper from 10 s, the joint friction (damping and losses) doubled at
# 10 s, every spring 15 % softer, the reality gap
CONDITIONS: dict[str, dict] = {
    "nominal": {},
    "payload-0.6": {"plant.payload_kg": 0.6, "plant.payload_s": 10.0},
    "payload-1.5": {"plant.payload_kg": 1.5, "plant.payload_s": 10.0},
    "friction-x2": {"plant.friction_scale": 2.0, "plant.friction_switch_s": 10.0},
    "springs-15": {"plant.stiffness_scale": 0.85},
    "gap": {"plant.gap": GAP_SIZE, "plant.gap_seed": GAP_SEED},
}


@dataclasses.dataclass(frozen=True)
class CompareSection:
    """What the comparison runs: ``methods`` and ``conditions`` (comma-separated names
    of :data:`METHODS` and :data:`CONDITIONS`; empty: all), ``ilc`` (names of
    :data:`ILC_METHODS`, run on the repeated reference; ``none``: no ILC), the
    ``train_seeds`` its grid chooses on and the ``heldout_seeds`` it reports."""

    section: ClassVar[str] = "compare"

    methods: str = ""
    ilc: str = "ilc-p,ilc-gradient"
    conditions: str = ""
    train_seeds: tuple[int, ...] = (301, 302, 303)
    heldout_seeds: tuple[int, ...] = (401, 402, 403, 404, 405)

    def __post_init__(self):
        if not self.train_seeds or not self.heldout_seeds:
            raise ConfigError("compare needs train_seeds and heldout_seeds")
        if set(self.train_seeds) & set(self.heldout_seeds):
            raise ConfigError("compare.train_seeds and heldout_seeds must not share a seed")
        self.method_list(), self.ilc_list(), self.condition_list()  # names checked

    def method_list(self) -> list[Method]:
        names = [m.strip() for m in self.methods.split(",") if m.strip()] or list(METHODS)
        unknown = [m for m in names if m not in METHODS]
        if unknown:
            raise ConfigError(f"compare.methods: unknown {unknown}; choose from {list(METHODS)}")
        return [METHODS[m] for m in names]

    def ilc_list(self) -> list[ILCMethod]:
        names = [m.strip() for m in self.ilc.split(",") if m.strip() and m.strip() != "none"]
        unknown = [m for m in names if m not in ILC_METHODS]
        if unknown:
            raise ConfigError(f"compare.ilc: unknown {unknown}; choose from {list(ILC_METHODS)}")
        return [ILC_METHODS[m] for m in names]

    def condition_list(self) -> list[str]:
        names = [c.strip() for c in self.conditions.split(",") if c.strip()] or list(CONDITIONS)
        unknown = [c for c in names if c not in CONDITIONS]
        if unknown:
            raise ConfigError(
                f"compare.conditions: unknown {unknown}; choose from {list(CONDITIONS)}"
            )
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
        "1 s retraining, the exact model and PD, under a payload, doubled friction, softer "
        "springs and a reality gap (every link's mass, centre of mass and inertia +-20 %, "
        "draw 1) that the network's training data, the models and the drive's feedforward "
        "do not know"
    ),
    "run.duration_s, schedule.slow_period_s": (
        "60 s with updates every 20 s (the paper: 125 s, every 25 s), so that every method "
        "x condition x reference x grid value runs on a CPU in minutes"
    ),
}


def _grid(config, method: Method) -> list[float]:
    if method.rate is None:
        return [math.nan]
    base = method.default if method.default is not None else float(get(config, method.rate))
    k = np.arange(GRID_POINTS) - (GRID_POINTS - 1) / 2
    return [float(base * GRID_SPAN ** (x / (GRID_POINTS - 1))) for x in k]


def _configs(config, method, values, conditions, seeds):
    # each method judged on its own: no supervisor (an arm of one's own has it on), and
    # in the paper's form unless it is the desired-form method (an arm of one's own may
    # default to the desired form)
    base = with_overrides(
        config,
        {"controller.supervisor": False, "controller.form": "paper", **method.overrides},
    )
    if method.default is not None and method.rate:
        base = with_overrides(base, {method.rate: method.default})
    out, keys = [], []
    for v in values:
        for cond in conditions:
            for s in seeds:
                fields = {**CONDITIONS[cond], "reference.seed": s}
                if method.rate is not None:
                    fields[method.rate] = v
                out.append(with_overrides(base, fields))
                keys.append((v, cond, s))
    return out, keys


def _errors(config, logs, n):
    """Per rollout: the whole run's and the last window's Frobenius norm, the per-joint
    ℓ₂, whether it diverged, and ``‖e(t)‖`` per second (for the figure)."""
    t = np.asarray(logs.t[0])
    e = np.asarray(logs.e)
    rows = []
    hz = int(round(config.run.control_hz))
    for i in range(n):
        ts, es = config.samples(t, e[i])
        whole, last = window_frobenius(ts, es, config.windows())
        per_second = np.sqrt(
            np.sum(np.square(e[i][: (len(t) // hz) * hz]).reshape(-1, hz, e.shape[-1]), (1, 2))
        )
        rows.append(
            {
                "frobenius": whole,
                "last_window": last,
                "l2": np.sqrt(np.sum(es**2, axis=0)).tolist(),
                "diverged": diverged(es, config.run.divergence_bound),
                "per_second": per_second,
            }
        )
    return rows


def _median(xs):
    xs = [x for x in xs if np.isfinite(x)]
    return float(np.median(xs)) if xs else math.nan


def choose_rate(values: list, runs: dict) -> tuple:
    """``(chosen, scores, diverged)``: the value of ``values`` with the lowest median
    error over its training runs (``runs[v]``: ``(error, diverged)`` pairs) among those
    with no diverged run (a value that diverges on some runs would otherwise win on the
    median of the rest); the middle value where none is eligible. ``scores[v]``: the
    median over the runs that did not diverge; ``diverged[v]``: how many did."""
    scores = {v: _median([e for e, gone in runs[v] if not gone]) for v in values}
    diverged = {v: sum(gone for _, gone in runs[v]) for v in values}
    eligible = {v: x for v, x in scores.items() if not diverged[v] and np.isfinite(x)}
    chosen = min(eligible, key=eligible.get) if eligible else values[len(values) // 2]
    return chosen, scores, diverged


def run_method(config, method: Method, conditions, progress=True) -> dict:
    """One method's grid over conditions and training and held-out references, in one
    batch: the chosen rate and, with the default and the chosen rate, each condition's
    held-out errors."""
    c = config.compare
    seeds = [*c.train_seeds, *c.heldout_seeds]
    train, held = set(c.train_seeds), set(c.heldout_seeds)
    values = _grid(config, method)
    default = values[len(values) // 2]
    first = None  # the first grid's rows: the hand-set default's results
    compile_s = wall = 0.0
    rollouts = 0
    for shift in range(GRID_SHIFTS + 1):
        configs, keys = _configs(config, method, values, conditions, seeds)
        t0 = time.perf_counter()
        if progress:
            print(
                f"{method.name}: {len(configs)} rollouts ({len(values)} rates x "
                f"{len(conditions)} conditions x {len(seeds)} references) …",
                flush=True,
            )
        _, _, fn = program(configs[0])
        inputs, schedule = batch_inputs(configs)
        compiled = fn.lower(inputs, schedule).compile()
        t1 = time.perf_counter()
        _, logs, _ = compiled(inputs, schedule)
        jax.block_until_ready(logs.e)
        compile_s, wall = compile_s + t1 - t0, wall + time.perf_counter() - t1
        rows = list(zip(keys, _errors(config, logs, len(configs)), strict=True))
        ticks = len(np.asarray(logs.t[0]))
        rollouts += len(configs)
        del logs
        first = rows if first is None else first
        runs = {v: [r for (vv, _, s), r in rows if vv == v and s in train] for v in values}
        chosen, scores, gone = choose_rate(
            values, {v: [(r["frobenius"], bool(r["diverged"])) for r in runs[v]] for v in values}
        )
        if not method.rate or any(not gone[v] and np.isfinite(scores[v]) for v in values):
            break
        if shift < GRID_SHIFTS:  # every value diverged somewhere: the grid moved down
            values = [v / GRID_SPAN for v in values]
            if progress:
                print(f"{method.name}: every rate diverged on a training run; the grid moved down")
    result = {
        "about": method.about,
        "rate": method.rate,
        "grid": values if method.rate else [],
        "grid_shifts": shift if method.rate else 0,
        "train_score": [scores[v] for v in values] if method.rate else [],
        "train_diverged": [gone[v] for v in values] if method.rate else [],
        "default": default if method.rate else None,
        "tuned": chosen if method.rate else None,
        "compile_s": compile_s,
        "run_s": wall,
        "rollouts": rollouts,
        "us_per_rollout_tick": 1e6 * wall / (rollouts * ticks),
        "conditions": {},
    }
    for cond in conditions:
        out = {}
        for label, v, part in (("default", default, first), ("tuned", chosen, rows)):
            sel = [
                r
                for (vv, cc, s), r in part
                if (vv == v or not method.rate) and cc == cond and s in held
            ]
            out[label] = {
                "frobenius": [r["frobenius"] for r in sel],
                "last_window": [r["last_window"] for r in sel],
                "l2": [r["l2"] for r in sel],
                "diverged": [bool(r["diverged"]) for r in sel],
                "per_second": np.median([r["per_second"] for r in sel], axis=0).tolist(),
            }
        result["conditions"][cond] = out
    if progress:
        done = f"{method.name}: built and compiled in {compile_s:.1f} s, ran in {wall:.1f} s"
        print(done + (f"; {method.rate} = {chosen:g} chosen" if method.rate else ""), flush=True)
    return result


def _edge(value, grid, shifts=0) -> str:
    """`` (grid's edge)`` where the chosen value is the grid's smallest or largest: the
    best may lie beyond it; where the grid moved down (every value around the default
    diverged), by how much."""
    moved = (
        f" (grid moved down ×{GRID_SPAN**shifts:g}: every value above diverged)" if shifts else ""
    )
    return moved + (" (grid's edge)" if grid and value in (min(grid), max(grid)) else "")


def _cell(xs, gone, digits=3):
    kept = [x for x, g in zip(xs, gone, strict=True) if not g]
    if not kept:
        return "diverged"
    text = f"{np.median(kept):.{digits}f} ({min(kept):.{digits}f}…{max(kept):.{digits}f})"
    return text + (f", {sum(gone)} diverged" if any(gone) else "")


def _tables(config, results, conditions) -> list[str]:
    c = config.compare
    (a, b), (w, _) = config.windows()
    whole, last = f"{b - a:g} s", f"last {b - w:g} s"
    lines = [
        f"# {config.name}",
        "",
        "Tracking error on held-out references "
        f"{', '.join(str(int(s)) for s in c.heldout_seeds)} (Frobenius norm over all joints, "
        f"rad, at {config.run.metric_hz:g} Hz): median (min…max) over the references, over "
        f"the whole {whole} run and its {last}. Tuned: the method's rate chosen from "
        f"{GRID_POINTS} values (the default, the middle one, among them) by the median "
        f"whole-run error over the conditions on training references "
        f"{', '.join(str(int(s)) for s in c.train_seeds)}, among the values that diverge "
        "on none of them.",
    ]
    lines += [
        "",
        f"## Summary: the {last}, tuned rates (median over the held-out references, rad)",
        "",
        "| method | " + " | ".join(conditions) + " |",
        "|---|" + "---|" * len(conditions),
    ]
    for name, r in results.items():
        cells = [
            f"{_final(r, c):.3f}" if np.isfinite(_final(r, c)) else "diverged" for c in conditions
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for cond in conditions:
        pd = results.get("pd", {}).get("conditions", {}).get(cond, {}).get("default")
        lines += [
            "",
            f"## {cond}",
            "",
            f"| method | default: whole run | default: {last} | tuned: whole run | "
            f"tuned: {last} | whole run below PD % (tuned) | rate (tuned) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r in results.items():
            d, t = r["conditions"][cond]["default"], r["conditions"][cond]["tuned"]
            vs = ""
            if pd is not None:
                ratios = [
                    100 * (1 - a / b)
                    for a, b, g in zip(t["frobenius"], pd["frobenius"], t["diverged"], strict=True)
                    if not g
                ]
                vs = f"{np.median(ratios):.0f}" if ratios else "diverged"
            rate = (
                f"{r['rate']} = {r['tuned']:.3g}{_edge(r['tuned'], r['grid'], r.get('grid_shifts', 0))}"
                if r["rate"]
                else ""
            )
            lines.append(
                f"| {name} | {_cell(d['frobenius'], d['diverged'])} | "
                f"{_cell(d['last_window'], d['diverged'])} | "
                f"{_cell(t['frobenius'], t['diverged'])} | "
                f"{_cell(t['last_window'], t['diverged'])} | {vs} | {rate} |"
            )
    lines += [
        "",
        "## Compute",
        "",
        f"One compiled program per method, all its rollouts in one batch, on "
        f"{jax.devices()[0].platform} (µs per rollout and tick: the run's time, without "
        "building and compiling, over rollouts × ticks):",
        "",
        "| method | rollouts | µs per rollout-tick | run s | build + compile s |",
        "|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines.append(
            f"| {name} | {r['rollouts']} | {r['us_per_rollout_tick']:.1f} | "
            f"{r['run_s']:.1f} | {r['compile_s']:.1f} |"
        )
    lines += ["", "Methods:", ""]
    lines += [f"- **{name}**: {r['about']}" for name, r in results.items()]
    return lines


# the peers that differ from the paper's controller in one part, for the attribution
PARTS = (
    ("basis", "slotine-li", "the rigid-body regressor in the network's place"),
    ("law", "neural-fly", "Neural-Fly's covariance law on the same frozen regressor"),
    ("form", "paper-desired", "the regressor along the reference"),
    ("rate", "paper-online", "online backpropagation every 20 s"),
    ("rate", "dmrac", "retraining every 1 s"),
    ("training", "paper-closed-loop", "the regressor trained through the closed loop"),
)


def _final(r, cond, label="tuned"):
    x = r["conditions"][cond][label]
    kept = [v for v, g in zip(x["last_window"], x["diverged"], strict=True) if not g]
    return float(np.median(kept)) if kept else math.inf


def _attribution_lines(config, results, conditions) -> list[str]:
    """Per condition: which method ends lowest (the last window, tuned, median over
    held-out references) and by how much; the paper's controller against each peer
    that differs from it in one part."""
    if "paper" not in results:
        return []
    lines = [
        "",
        "## Which method ends lowest, and what holds the paper's controller back",
        "",
        "The last window's error, tuned rates, median over the held-out references; "
        "each part measured as the peer that differs from the paper's controller in "
        "that part alone (negative: the peer ends lower).",
        "",
    ]
    for cond in conditions:
        finals = {n: _final(r, cond) for n, r in results.items()}
        ranked = sorted((v, n) for n, v in finals.items() if np.isfinite(v))
        if not ranked:
            continue
        best_v, best = ranked[0]
        paper = finals["paper"]
        text = f"- **{cond}**: lowest {best} ({best_v:.3f} rad)"
        if len(ranked) > 1:
            text += f", the next ({ranked[1][1]}) {100 * (ranked[1][0] / best_v - 1):.0f} % above"
        text += f"; the paper's controller {paper:.3f} rad"
        if best != "paper" and np.isfinite(paper):
            text += f", {100 * (paper / best_v - 1):.0f} % above {best}"
        parts = []
        for part, peer, what in PARTS:
            if peer in finals and np.isfinite(finals[peer]) and np.isfinite(paper):
                parts.append(f"{part} ({peer}, {what}): {100 * (finals[peer] / paper - 1):+.0f} %")
        lines.append(text + (". " + "; ".join(parts) + "." if parts else "."))
    return lines


def _figure(path: Path, results, cond: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for name, r in results.items():
        y = r["conditions"][cond]["tuned"]["per_second"]
        ax.semilogy(np.arange(len(y)) + 1, y, label=name)
    ax.set_xlabel("time, s")
    ax.set_ylabel("‖e‖ over each second, rad (median over held-out references)")
    ax.set_title(f"Baxter, {cond}: tracking error per method (tuned rates)")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def baxter_compare(config, out: Path, progress):
    """Every method over every condition (:data:`METHODS`, :data:`CONDITIONS`)."""
    named = config.compare.method_list()
    methods = [m for m in named if m.applies(config)]
    left_out = [m for m in named if not m.applies(config)]
    conditions = config.compare.condition_list()
    parts = out / "parts"  # each method's result as it finishes: --resume keeps them

    def part(name, make):
        path = parts / f"{name}.json"
        if path.exists():
            if progress:
                print(f"{name}: kept from {path}", flush=True)
            return json.loads(path.read_text())
        result = make()
        parts.mkdir(parents=True, exist_ok=True)
        storage.write_json(path, result)
        return result

    results = {
        m.name: part(m.name, lambda m=m: run_method(config, m, conditions, progress))
        for m in methods
    }
    lines = _tables(config, results, conditions)
    for m in left_out:
        lines += [
            "",
            f"Left out: {m.name} (its network is trained from {m.network_for}; this arm's "
            f"is {config.controller.network}).",
        ]
    lines += _attribution_lines(config, results, conditions)
    learned = {
        m.name: part(m.name, lambda m=m: run_ilc(config, m, conditions, progress))
        for m in config.compare.ilc_list()
    }
    if learned:
        lines += _ilc_lines(config, learned, conditions)
    for cond in conditions:
        _figure(out / f"error-{cond}.png", results, cond)
    gone = [
        f"{n}, {c} ({label})"
        for n, r in results.items()
        for c, x in r["conditions"].items()
        for label in ("default", "tuned")
        if any(x[label]["diverged"])
    ]
    gone += [
        f"{n}, {c} ({label})"
        for n, r in learned.items()
        for c, x in r["conditions"].items()
        for label in ("default", "tuned")
        if any(x[label]["diverged"])
    ]
    metrics = {
        "methods": results,
        "ilc": learned,
        "conditions": {c: CONDITIONS[c] for c in conditions},
        "gap": {"size": GAP_SIZE, "seed": GAP_SEED},
    }
    return ProtocolResult(metrics, lines, (), tuple(gone))


def _ilc_update(method, U, E, E_probe, gains, dt):
    """The learned commands ``U`` ``(B, T, n)`` after a trial's errors ``E`` (and the
    probe trial's, for gradient ILC), every rollout at once."""
    time_first = [None if x is None else np.swapaxes(x, 0, 1) for x in (U, E, E_probe)]
    u, e, e_probe = time_first
    if method.kind == "p-type":
        new = ilc.p_type_update(u, e, gains, ILC_LEAD, ILC_Q_HZ, dt)
    else:
        new = ilc.normalised_gradient_step(u, e, e_probe, ILC_EPS, gains)
    return np.swapaxes(new, 0, 1)


def run_ilc(config, method: ILCMethod, conditions, progress=True) -> dict:
    """``ILC_TRIALS`` trials of the PD loop with the learned command, each method gain
    on the grid × condition × reference one rollout of one batch per trial (the probe
    trials of gradient ILC a batch of their own)."""
    c = config.compare
    seeds = [*c.train_seeds, *c.heldout_seeds]
    k = np.arange(GRID_POINTS) - (GRID_POINTS - 1) / 2
    gains = [float(method.gain * GRID_SPAN ** (x / (GRID_POINTS - 1))) for x in k]
    trial_s = config.run.window_s
    trial = with_overrides(config, {"controller.kind": "pd", "run.duration_s": trial_s})
    configs, keys = [], []
    for g in gains:
        for cond in conditions:
            for s in seeds:
                configs.append(with_overrides(trial, {**CONDITIONS[cond], "reference.seed": s}))
                keys.append((g, cond, s))
    _, _, fn = program(configs[0])
    inputs, schedule = batch_inputs(configs)
    dt = 1.0 / config.run.control_hz
    n_ticks, n = trial.n_ticks, len(np.asarray(inputs.q0[0]))
    base = inputs.reference
    t0 = time.perf_counter()
    U = np.zeros((len(configs), n_ticks, n))
    rollout_gains = np.asarray([g for g, _, _ in keys])[:, None]  # (B, 1)

    def run(U):
        ref = ilc.Learned(base, jnp.asarray(U, jnp.float32), dt)
        _, logs, _ = fn(inputs.replace(reference=ref), schedule)
        return np.asarray(logs.e, np.float64)

    history = []
    for it in range(ILC_TRIALS):
        E = run(U)
        history.append(np.sqrt(np.sum(E**2, axis=(1, 2))).tolist())
        if progress:
            print(
                f"{method.name}: trial {it + 1}/{ILC_TRIALS}, median error "
                f"{np.median(history[-1]):.3f} rad",
                flush=True,
            )
        if it == ILC_TRIALS - 1:
            break
        probe = None
        if method.kind == "gradient":
            reversed_e = ilc.reversed_probe(np.swapaxes(U, 0, 1), np.swapaxes(E, 0, 1), ILC_EPS)
            probe = run(np.swapaxes(reversed_e, 0, 1))
        U = _ilc_update(method, U, E, probe, rollout_gains, dt)
    wall = time.perf_counter() - t0
    history = np.asarray(history)  # (trials, rollouts)
    gone = np.asarray([[not np.isfinite(x) or x > 1e3 for x in row] for row in history])

    train, held = set(c.train_seeds), set(c.heldout_seeds)
    runs = {g: [i for i, (gg, _, s) in enumerate(keys) if gg == g and s in train] for g in gains}
    chosen, scores, failed = choose_rate(
        gains, {g: [(history[-1, i], bool(gone[:, i].any())) for i in runs[g]] for g in gains}
    )
    default = gains[len(gains) // 2]
    result = {
        "about": method.about,
        "gain_grid": gains,
        "train_score": list(scores.values()),
        "train_diverged": list(failed.values()),
        "default": default,
        "tuned": chosen,
        "trial_s": trial_s,
        "trials": ILC_TRIALS,
        "run_s": wall,
        "conditions": {},
    }
    for cond in conditions:
        out = {}
        for label, g in (("default", default), ("tuned", chosen)):
            idx = [i for i, (gg, cc, s) in enumerate(keys) if gg == g and cc == cond and s in held]
            out[label] = {
                "per_trial": history[:, idx].tolist(),
                "diverged": [bool(gone[:, i].any()) for i in idx],
            }
        result["conditions"][cond] = out
    return result


def _ilc_lines(config, results, conditions) -> list[str]:
    lines = [
        "",
        "## Iterative learning control: the reference repeated",
        "",
        f"Trials of {config.run.window_s:g} s from rest on the same reference and condition; "
        "the PD baseline plus the learned command. Frobenius norm of a trial's error "
        f"(rad), median over the held-out references: trial 1 (PD alone) and trial "
        f"{ILC_TRIALS} with the default and the tuned gain.",
        "",
        "| method | condition | trial 1 | default: trial "
        f"{ILC_TRIALS}"
        f" | tuned: trial {ILC_TRIALS} | gain (tuned) |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        for cond in conditions:
            d, t = r["conditions"][cond]["default"], r["conditions"][cond]["tuned"]
            first = np.median(d["per_trial"][0])
            cells = [_cell(x["per_trial"][-1], x["diverged"]) for x in (d, t)]
            lines.append(
                f"| {name} | {cond} | {first:.3f} | {cells[0]} | {cells[1]} | "
                f"{r['tuned']:.3g}{_edge(r['tuned'], r['gain_grid'])} |"
            )
    return lines
