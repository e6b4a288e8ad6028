"""Running the comparison: the rule written first (``rule.json``), then each method's
tuning on training references (:func:`nacjax.compare.grid.search`, every batch of
:data:`~nacjax.compare.grid.GRID_POINTS` values × conditions × references one call of
one compiled program, the same shape every time) and its held-out runs with the
default and the chosen values, read from the tuning's output (:func:`run_method`; an
ILC method's trials, :func:`nacjax.compare.learned.run_ilc`); the scenario
``baxter-compare``'s protocol (:func:`baxter_compare`), its report written by
:mod:`nacjax.compare.report`."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import storage
from nacjax.compare import effort, report, verdict
from nacjax.compare.conditions import CONDITIONS, GAP_SEED, GAP_SIZE, UNSEEN
from nacjax.compare.grid import GRID_POINTS, Knob, tune, tuned_values
from nacjax.compare.learned import ILC, ILC_BOUND, run_ilc, trial_diverged
from nacjax.compare.methods import ILC_GAIN, Method
from nacjax.metrics import window_frobenius
from nacjax.progress import say
from nacjax.scenario.common import ConfigError, diverged
from nacjax.scenario.fields import get, with_overrides
from nacjax.scenario.program import batch_inputs, program
from nacjax.scenario.results import ProtocolResult

__all__ = ["ILC", "ILC_BOUND", "configs", "measure", "run_ilc", "run_method", "trial_diverged"]


def base_config(config, method: Method):
    """``config`` with ``method``'s overrides: each method judged on its own, with no
    supervisor (an arm of one's own has it on), in the paper's form unless the method
    says otherwise (an arm of one's own may default to the desired form)."""
    return with_overrides(
        config,
        {"controller.supervisor": False, "controller.form": "paper", **method.overrides},
    )


def knobs_of(config, method: Method) -> tuple[Knob, ...]:
    """``method``'s knobs with their defaults resolved on ``config`` (after its
    overrides, :func:`base_config`): a knob without one starts from the scenario's."""
    out = []
    for k in method.knobs:
        d = float(k.default if k.default is not None else get(config, k.field))
        if k.log and not d > 0:
            raise ConfigError(f"{method.name}: {k.field} = {d:g} cannot be searched on a log scale")
        out.append(dataclasses.replace(k, default=d))
    return tuple(out)


def configs(config, method: Method, points, conditions, seeds):
    """The rollouts of ``method``'s ``points`` (each field -> value, or one value of its
    one knob) × ``conditions`` × reference ``seeds`` as configs, and their keys
    ``(point index, condition, seed)``."""
    base = base_config(config, method)
    knobs = knobs_of(base, method)
    base = with_overrides(base, {k.field: k.default for k in knobs if k.field != ILC_GAIN})
    out, keys = [], []
    for i, p in enumerate(points):
        p = p if isinstance(p, dict) else {knobs[0].field: p}
        for cond in conditions:
            for s in seeds:
                fields = CONDITIONS[cond] if cond in CONDITIONS else UNSEEN[cond]
                out.append(with_overrides(base, {**fields, "reference.seed": s, **p}))
                keys.append((i, cond, s))
    return out, keys


def errors(config, logs, n, limits=None):
    """Per rollout: the whole run's and the last window's Frobenius norm, the per-joint
    ℓ₂, whether it diverged, ``‖e(t)‖`` per second (for the figure) and, with the
    command's ``limits``, its effort (:func:`nacjax.compare.effort.command_effort`)."""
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
        row = {
            "frobenius": whole,
            "last_window": last,
            "l2": np.sqrt(np.sum(es**2, axis=0)).tolist(),
            "diverged": diverged(es, config.run.divergence_bound),
            "per_second": per_second,
        }
        if limits is not None:
            row.update(effort.from_logs(logs, i, 1.0 / config.run.control_hz, limits))
        rows.append(row)
    return rows


class Batches:
    """One method's batches of rollouts, one compiled program for all of them where it
    can: every tuning batch is one size (``width``, set by the first), and a smaller
    batch (the held-out runs) is padded to it, its padding's rows dropped; with its
    build + compile and run times and the rollouts it ran (padding counted);
    ``keep_logs``: the last batch's fast-loop log kept (``logs``), to check by hand."""

    def __init__(self, config, method: Method, conditions, keep_logs: bool = False):
        self.config, self.method, self.conditions = config, method, conditions
        self.keep_logs, self.logs = keep_logs, None
        self.compiled: dict = {}
        self.width: int | None = None
        self.compile_s = self.run_s = 0.0
        self.rollouts = self.ticks = self.batches = 0

    def run(self, points, seeds, conditions=None) -> list:
        """``[(key, row), …]`` of ``points`` × conditions (``None``: the runner's) ×
        ``seeds`` (:func:`configs`)."""
        conditions = self.conditions if conditions is None else conditions
        batch, keys = configs(self.config, self.method, points, conditions, seeds)
        n = len(batch)
        self.width = n if self.width is None else self.width
        batch = batch + batch[-1:] * (self.width - n if n < self.width else 0)
        t0 = time.perf_counter()
        _, controller, fn = program(batch[0])
        inputs, schedule = batch_inputs(batch)
        if len(batch) not in self.compiled:
            say(f"{self.method.name}: compiling for batches of {len(batch)} rollouts …")
            self.compiled[len(batch)] = fn.lower(inputs, schedule).compile()
        t1 = time.perf_counter()
        _, logs, _ = self.compiled[len(batch)](inputs, schedule)
        jax.block_until_ready(logs.e)
        self.logs = logs if self.keep_logs else None
        self.compile_s += t1 - t0
        self.run_s += time.perf_counter() - t1
        self.batches += 1
        say(
            f"{self.method.name}: batch {self.batches} ({n} rollouts) ran in "
            f"{time.perf_counter() - t1:.0f} s"
        )
        self.rollouts += len(batch)
        self.ticks = len(np.asarray(logs.t[0]))
        limits = effort.command_limits(controller, np.asarray(logs.theta_m).shape[-1])
        return list(zip(keys, errors(self.config, logs, n, limits), strict=True))


def _held_out(rows, i, cond):
    sel = [r for (ii, cc, _), r in rows if ii == i and cc == cond]
    gone = [bool(r["diverged"]) for r in sel]
    out = {k: [r[k] for r in sel] for k in ("frobenius", "last_window", "l2")}
    out["diverged"] = gone
    out["per_second"] = np.median([r["per_second"] for r in sel], axis=0).tolist()
    out.update({k: [r[k] for r in sel] for k in effort.FIELDS})
    out["effort"] = effort.medians(sel, gone)
    return out


def run_method(
    config, method: Method, conditions, out: Path | None = None, runner=None, unseen=()
) -> dict:
    """One method: its tuning on the training references by the rule of
    ``config.compare`` (its output saved first), then the default and the chosen values
    on the held-out references, under ``conditions`` and the ``unseen`` ones: each
    condition's errors and effort (``runner``: the :class:`Batches` to run them with, a
    new one by default)."""
    c = config.compare
    knobs = knobs_of(base_config(config, method), method)
    runner = Batches(config, method, conditions) if runner is None else runner

    def evaluate(points):
        rows = runner.run(points, list(c.train_seeds))
        return [
            [(r["frobenius"], bool(r["diverged"])) for (ii, _, _), r in rows if ii == i]
            for i in range(len(points))
        ]

    tuning = tune(method.name, knobs, evaluate, c.rule())
    tuning.update(rollouts=runner.rollouts, tuned_wall=time.time())
    tuning = tuned_values(tuning, out, method.name)
    train_rollouts, heldout_wall = runner.rollouts, time.time()
    points = [tuning["default"], tuning["chosen"]] if knobs else [{}]
    heldout = [*conditions, *unseen]
    rows = runner.run(points, list(c.heldout_seeds), heldout)
    result = {
        "about": method.about,
        "knobs": [k.describe() for k in knobs],
        "default": tuning["default"],
        "tuned": tuning["chosen"],
        "tuning": tuning,
        "compile_s": runner.compile_s,
        "run_s": runner.run_s,
        "rollouts": runner.rollouts,
        "train_rollouts": train_rollouts,
        "heldout_wall": heldout_wall,
        "us_per_rollout_tick": 1e6 * runner.run_s / (runner.rollouts * runner.ticks),
        "conditions": {
            cond: {
                "default": _held_out(rows, 0, cond),
                "tuned": _held_out(rows, len(points) - 1, cond),
            }
            for cond in heldout
        },
    }
    chosen = ", ".join(f"{f} = {v:g}" for f, v in tuning["chosen"].items())
    say(
        f"{method.name}: built and compiled in {runner.compile_s:.1f} s, ran in "
        f"{runner.run_s:.1f} s" + (f"; {chosen} chosen" if chosen else "")
    )
    return result


def rule_record(config, methods, conditions) -> dict:
    """``rule.json``: the tuning rule as data, the training references and conditions it
    scores on, the budget in rollouts, and every method's knobs and their starting
    points, written before any method runs."""
    c = config.compare
    rule = c.rule()
    per_batch = GRID_POINTS * len(conditions) * len(c.train_seeds)
    knobs = {}
    for m in methods:
        knobs[m.name] = [k.describe() for k in knobs_of(base_config(config, m), m)]
    return {
        "rule": rule.as_dict(),
        "train_seeds": [int(s) for s in c.train_seeds],
        "heldout_seeds": [int(s) for s in c.heldout_seeds],
        "conditions": list(conditions),
        "unseen": c.unseen_list(),
        "rollouts_per_batch": per_batch,
        "budget_rollouts": rule.budget * per_batch,
        "ilc_budget_runs": ILC.budget,
        "knobs": knobs,
    }


def write_rule(out: Path, record: dict) -> None:
    """``out/rule.json`` with its time (``written_wall``); on a rerun in the same folder
    the recorded rule must be this one (a rule is not changed after runs were made): the
    same rule, references and conditions, and every method both name with the same
    knobs. A rerun may add methods (their knobs recorded with the time they were added,
    ``added_wall``) or leave some out."""
    path = Path(out) / "rule.json"
    new = json.loads(json.dumps(record))
    if not path.exists():
        storage.write_json(path, {**new, "written_wall": time.time()})
        return
    old = json.loads(path.read_text())
    shared = set(old["knobs"]) & set(new["knobs"])
    rest = ("knobs", "written_wall", "added_wall")
    same = {k: v for k, v in old.items() if k not in rest} == {
        k: v for k, v in new.items() if k not in rest
    }
    if not same or any(old["knobs"][m] != new["knobs"][m] for m in shared):
        raise ConfigError(f"{path} holds another tuning rule: run it in a fresh --out")
    added = {m: k for m, k in new["knobs"].items() if m not in old["knobs"]}
    if added:
        wall = {**old.get("added_wall", {}), **dict.fromkeys(added, time.time())}
        storage.write_json(path, {**old, "knobs": {**old["knobs"], **added}, "added_wall": wall})


def measure(config, out: Path) -> tuple[dict, dict]:
    """Every method ``config.compare`` names that applies to its arm, by its runner,
    after ``rule.json`` is written: ``(results, learned)``, the one-run methods' and the
    ILC methods' results by name. Each is saved in ``out/parts`` as it finishes, and
    kept from there on a rerun."""
    conditions = config.compare.condition_list()
    methods = [m for m in config.compare.method_list() if m.applies(config)]
    write_rule(out, rule_record(config, methods, conditions))
    parts = out / "parts"  # each method's result as it finishes: --resume keeps them

    def part(m):
        path = parts / f"{m.name}.json"
        if path.exists():
            say(f"{m.name}: kept from {path}")
            return json.loads(path.read_text())
        if m.runner == "ilc":  # trials of the repeated reference: the tuned conditions
            result = run_ilc(config, m, conditions, out)
        else:
            result = run_method(config, m, conditions, out, unseen=config.compare.unseen_list())
        parts.mkdir(parents=True, exist_ok=True)
        storage.write_json(path, result)
        return result

    results = {m.name: part(m) for m in methods if m.runner == "rollout"}
    learned = {m.name: part(m) for m in methods if m.runner == "ilc"}
    return results, learned


def baxter_compare(config, out: Path):
    """Every method over every condition (:data:`~nacjax.compare.methods.METHODS`,
    :data:`~nacjax.compare.conditions.CONDITIONS`)."""
    results, learned = measure(config, out)
    tuned_on = config.compare.condition_list()
    conditions = [*tuned_on, *config.compare.unseen_list()]
    left_out = [m for m in config.compare.method_list() if not m.applies(config)]
    recommended = verdict.verdict(results, conditions)
    lines = report.lines(config, results, learned, left_out, conditions, ILC.budget, tuned_on)
    lines += verdict.lines(recommended)
    for cond in conditions:
        report.figure(out / f"error-{cond}.png", results, cond)
    metrics = {
        "rule": json.loads((out / "rule.json").read_text()),
        "methods": results,
        "ilc": learned,
        "recommended": recommended,
        "conditions": {c: CONDITIONS[c] for c in tuned_on},
        "unseen": {c: UNSEEN[c] for c in conditions if c not in tuned_on},
        "gap": {"size": GAP_SIZE, "seed": GAP_SEED},
    }
    return ProtocolResult(metrics, lines, (), tuple(report.diverged_runs(results, learned)))
