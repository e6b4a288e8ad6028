"""Systems I (online learning) and II (none) of a scenario, measured side by side: the
measurement ``pendulum-friction`` and ``baxter-exp2`` share, its warnings and the runs
that diverged."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from nacjax import networks
from nacjax.controllers.supervisor import takeover
from nacjax.experiments import tables, warnings
from nacjax.experiments.rollouts import (
    saturated_fraction,
    seed_configs,
    timed_run,
    torque_limited_fraction,
    update_rows,
)
from nacjax.feedforward import feedforward_error
from nacjax.metrics import window_frobenius
from nacjax.scenario.common import diverged
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.results import ProtocolResult

SYSTEMS = ("I", "II")


class TwoSystems(NamedTuple):
    """What :func:`run_two_systems` measured: ``t`` and the tracking errors ``e``
    ``(2, T, n)`` of systems I and II at the scenario's reference, its ``windows``, each
    system's numbers (``systems['I']``, ``['II']``), the run's ``wall`` seconds and,
    over the other reference seeds, ``more`` (``None`` without them)."""

    plant: object
    t: np.ndarray
    e: np.ndarray
    windows: list
    systems: dict
    wall: float
    more: dict | None


def run_two_systems(config) -> TwoSystems:
    """Systems I (``online_learning``) and II (not) of ``config``, in one batch, with
    the same pair on each of the reference's ``more_seeds`` (their windows' Frobenius
    norms in ``more``: per system, a list over seeds). Progress lines as
    :mod:`nacjax.progress` says (none inside ``progress.quiet()``)."""
    seeds = seed_configs(config)
    configs = [
        with_overrides(c, {"schedule.online_learning": on}) for c in seeds for on in (True, False)
    ]
    plant, carry, logs, updates, wall = timed_run(configs, config.name)
    t = np.asarray(logs.t[0])
    e = np.asarray(logs.e)
    ts, _ = config.samples(t, e[0])
    es = [config.samples(t, e[i])[1] for i in range(len(configs))]
    windows = config.windows()
    systems = {}
    saturated = saturated_fraction(logs)
    torque = torque_limited_fraction(logs, plant)
    for i, label in enumerate(SYSTEMS):
        sel = [(ts >= a) & (ts < b) for a, b in windows]
        systems[label] = {
            "frobenius": window_frobenius(ts, es[i], windows),
            "mean_abs": [float(np.mean(np.abs(es[i][m]))) if m.any() else 0.0 for m in sel],
            "max_abs": [float(np.max(np.abs(es[i][m]))) if m.any() else 0.0 for m in sel],
            "diverged": diverged(es[i], config.run.divergence_bound),
            "a_norm_end": float(np.asarray(logs.a_norm)[i, -1]),
            "updates": update_rows(updates, i, config.run.control_hz),
            "saturated_fraction": float(saturated[i]),
            "supervisor_s": takeover(np.asarray(logs.fault[i]), t),
        }
        if torque is not None:
            systems[label]["torque_limited_fraction"] = torque[i].tolist()
    ff = learned_feedforward(config, configs, plant, carry)
    for i, label in enumerate(SYSTEMS):
        systems[label]["feedforward"] = (
            None
            if ff is None
            else {"window": ff["window"], "error": ff["error"][i], "ratio": ff["ratio"][i]}
        )
    more = None if len(seeds) == 1 else _other_seeds(config, seeds, ts, es, ff)
    return TwoSystems(plant, t, e[:2], windows, systems, wall, more)


def _other_seeds(config, seeds, ts, es, ff) -> dict:
    """Both systems' windows on the other references (rollouts 2, 3, … of the batch)."""
    windows = config.windows()
    more = {"seeds": [int(c.reference.seed) for c in seeds[1:]]}
    for k, label in enumerate(SYSTEMS):
        frob = [window_frobenius(ts, es[i], windows) for i in range(2 + k, len(es), 2)]
        gone = [diverged(es[i], config.run.divergence_bound) for i in range(2 + k, len(es), 2)]
        # a reference where the system diverged is named, not averaged into the spread
        kept = [f for f, g in zip(frob, gone, strict=True) if not g]
        more[label] = {
            "frobenius": frob,
            "frobenius_spread": tables.spread(kept) if kept else None,
            "diverged": gone,
        }
        if ff is not None:
            more[label]["feedforward_error"] = ff["error"][2 + k :: 2]
    return more


def learned_feedforward(config, configs, plant, carry) -> dict | None:
    """Each rollout's network at the end of the run (the regressor its slow updates
    left, its final ``â``) against the exact model, over the last window, told the
    payload in effect then (:mod:`nacjax.feedforward`); ``None`` for the exact model
    itself or a run without a slow loop."""
    learner = getattr(carry, "slow", None)
    if learner is None or config.controller.network == networks.EXACT:
        return None
    start, end = config.windows()[-1]
    payload, on_s = config.plant.payload()
    if on_s > start:
        payload = 0.0
    net, _ = config.network_and_params(plant)
    final = networks.NetworkParams(regressor=learner.active, a=carry.fast.ctrl.a_hat)
    refs = [c.make_reference(plant) for c in configs]
    rate = config.run.metric_hz
    ff = feedforward_error(
        plant, net, final, refs, end - start, rate, start, payload, per_reference=True
    )
    return {"window": [start, end], **ff}


def two_systems_warnings(result: TwoSystems) -> list[str]:
    """What makes the two systems' numbers mean less than they seem: a command at its
    limits, a supervisor that took over, a servo torque at its force range."""
    systems = result.systems
    labels = ("system I", "system II")
    frac = [systems[s]["saturated_fraction"] for s in SYSTEMS]
    out = warnings.saturation_warnings(frac, labels)
    for s, label in zip(SYSTEMS, labels, strict=True):
        when = systems[s].get("supervisor_s")
        if when is not None:
            out.append(
                f"{label}: the supervisor handed over to PD at t = {when:.2f} s; its numbers "
                "from then are PD's, with â reset"
            )
    if "torque_limited_fraction" in systems["I"]:
        torque = [systems[s]["torque_limited_fraction"] for s in SYSTEMS]
        out += warnings.torque_warnings(torque, labels, result.plant.joint_names)
    return out


def two_systems_diverged(result: TwoSystems) -> tuple[str, ...]:
    """The systems that diverged at the scenario's reference (``'I'``) or at one of the
    other seeds (``'II, reference seed 103'``)."""
    systems, more = result.systems, result.more
    gone = [s for s in SYSTEMS if systems[s]["diverged"]]
    if more:
        gone += [
            f"{s}, reference seed {seed}"
            for s in SYSTEMS
            for seed, d in zip(more["seeds"], more[s]["diverged"], strict=True)
            if d
        ]
    return tuple(gone)


def two_systems_protocol(report_fn):
    """The protocol of a two-systems scenario ``(config, out) -> ProtocolResult``: measure
    (:func:`run_two_systems`), warn, and report with ``report_fn(config, result, out) ->
    (metrics, lines)`` (``table.md``'s lines, ``metrics.json``, ``tracking_error.png``)."""

    def protocol(config, out: Path) -> ProtocolResult:
        result = run_two_systems(config)
        metrics, lines = report_fn(config, result, out)
        warnings = tuple(two_systems_warnings(result))
        return ProtocolResult(metrics, lines, warnings, two_systems_diverged(result))

    return protocol
