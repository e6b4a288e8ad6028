"""``baxter-exp1`` and its variants: the PD baseline against the adaptive controller
(and, on an arm of one's own, the exact model in the network's place) on the
scenario's reference and its other seeds. Measured (:func:`measure_exp1`), warned
(:func:`exp1_warnings`), reported (:func:`nacjax.experiments.report.exp1_report`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np

from nacjax import networks
from nacjax.experiments import report, tables, warnings
from nacjax.experiments.rollouts import (
    saturated_fraction,
    seed_configs,
    timed_run,
    torque_limited_fraction,
)
from nacjax.feedforward import feedforward_error
from nacjax.metrics import per_joint_norms
from nacjax.scenario import rate_check
from nacjax.scenario.common import diverged
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.registry import registered
from nacjax.scenario.results import ProtocolResult

LABELS = {"pd": "PD", "exact": "exact model"}  # a controller's name in the warnings


class Exp1(NamedTuple):
    """What :func:`measure_exp1` measured, per controller (``'pd'``, ``'adaptive'``,
    ``'exact'`` where it ran): at the scenario's reference the times ``t``, the desired
    ``q_d`` and each controller's positions ``q`` ``(T, n)``; over every reference
    (``seeds``, the scenario's first) each controller's supervisor ``fault`` ``(B, T)``
    and whether it ``diverged``; the numbers of ``controllers`` (per-joint norms at the
    scenario's reference, saturation, wall time), their ``improvement`` over PD, the
    ``samples`` compared, the other references' numbers (``more``, ``None`` without
    them) and the network's ``feedforward`` error (``None`` for the exact model)."""

    plant: object
    t: np.ndarray
    q_d: np.ndarray
    q: dict
    fault: dict
    seeds: list
    diverged: dict
    controllers: dict
    improvement: dict
    samples: int
    more: dict | None
    feedforward: dict | None


def _kinds(config) -> dict:
    kinds = {"pd": {"controller.kind": "pd"}, "adaptive": {"controller.kind": "adaptive"}}
    if config.plant.model and config.controller.network != networks.EXACT:
        # on an arm of one's own, the bound of any network beside the network's row
        kinds["exact"] = {"controller.kind": "adaptive", "controller.network": networks.EXACT}
        if config.controller.network in networks.RIGID_BODIES:
            # the rigid-body regressor's law (Slotine-Li's rate) is not the exact
            # model's: its row keeps the scenario's law
            law = registered()[config.name].config().law
            kinds["exact"].update(
                {f"law.{f.name}": getattr(law, f.name) for f in dataclasses.fields(law)}
            )
    return kinds


def measure_exp1(config) -> Exp1:
    """Each controller of ``config`` on the scenario's reference and its
    ``reference.more_seeds``, one batch per controller."""
    seeds = seed_configs(config)
    runs = {}
    for kind, fields in _kinds(config).items():
        cs = [with_overrides(c, fields) for c in seeds]
        plant, _, logs, _, wall = timed_run(cs, f"{config.name} {kind}")
        runs[kind] = (logs, wall)
    t = np.asarray(runs["pd"][0].t[0])
    controllers, norms = {}, {}
    gone = {}  # kind -> diverged at each reference (the scenario's first)
    for kind, (logs, wall) in runs.items():
        e = np.asarray(logs.e)
        samples = [config.samples(t, e[i]) for i in range(len(seeds))]
        ts, _ = samples[0]
        norms[kind] = [per_joint_norms(x[1]) for x in samples]
        gone[kind] = [diverged(x[1], config.run.divergence_bound) for x in samples]
        controllers[kind] = {
            **norms[kind][0],
            "diverged": gone[kind][0],
            "saturated_fraction": float(saturated_fraction(logs)[0]),
            "wall_s": wall,
        }
        torque = torque_limited_fraction(logs, plant)
        if torque is not None:
            controllers[kind]["torque_limited_fraction"] = torque[0].tolist()
    imp = {
        k: tables.improvement(controllers["pd"][k], controllers["adaptive"][k])
        for k in ("l2", "linf")
    }
    if "exact" in controllers:
        imp["exact_l2"] = tables.improvement(controllers["pd"]["l2"], controllers["exact"]["l2"])
    return Exp1(
        plant=plant,
        t=t,
        q_d=np.asarray(runs["pd"][0].q_d[0]),
        q={k: np.asarray(logs.q[0]) for k, (logs, _) in runs.items()},
        fault={k: np.asarray(logs.fault) for k, (logs, _) in runs.items()},
        seeds=[int(c.reference.seed) for c in seeds],
        diverged=gone,
        controllers=controllers,
        improvement=imp,
        samples=int(len(ts)),
        more=_other_seeds(seeds, norms, gone),
        feedforward=_feedforward(config, seeds, plant),
    )


def _other_seeds(seeds, norms, gone) -> dict | None:
    """PD's and the adaptive controller's norms and the improvement on each other
    reference, and its spread over those where no controller diverged."""
    if len(seeds) == 1:
        return None
    per_seed = [
        tables.improvement(norms["pd"][i]["l2"], norms["adaptive"][i]["l2"])
        for i in range(1, len(seeds))
    ]
    rows = [[*x, float(np.nanmean(x))] for x in per_seed]  # joints, then the mean
    # a reference where a controller diverged is named, not averaged into the spread
    kept = [r for i, r in enumerate(rows, 1) if not any(g[i] for g in gone.values())]
    return {
        "seeds": [int(c.reference.seed) for c in seeds[1:]],
        "pd_l2": [n["l2"] for n in norms["pd"][1:]],
        "adaptive_l2": [n["l2"] for n in norms["adaptive"][1:]],
        "l2_improvement_percent": per_seed,
        "l2_improvement_spread": tables.spread(kept) if kept else None,
        "diverged": {k: g[1:] for k, g in gone.items()},
    }


def _feedforward(config, seeds, plant) -> dict | None:
    """The network's feedforward error against the exact model along each reference
    (:mod:`nacjax.feedforward`); ``None`` where the network is the exact model."""
    if config.controller.network == networks.EXACT:
        return None
    c = with_overrides(config, {"controller.kind": "adaptive"})
    net, params = c.network_and_params(plant)
    refs = [s.make_reference(plant) for s in seeds]
    ff = feedforward_error(plant, net, params, refs, config.run.duration_s, config.run.metric_hz)
    return {"seeds": [int(s.reference.seed) for s in seeds], **ff}


def exp1_warnings(result: Exp1, config) -> list[str]:
    """What makes exp1's numbers mean less than they seem: commands or servo torques at
    their limits, a diverged or worse-than-PD controller at another reference, a
    supervisor that took over, and where the adaptive controller loses to PD, what to
    try."""
    plant, controllers, imp = result.plant, result.controllers, result.improvement
    labels = [LABELS.get(k, k) for k in controllers]
    out = warnings.saturation_warnings(
        [controllers[k]["saturated_fraction"] for k in controllers], labels
    )
    out += warnings.torque_limit_note(plant)
    if "torque_limited_fraction" in controllers["pd"]:
        out += warnings.torque_warnings(
            [controllers[k]["torque_limited_fraction"] for k in controllers],
            labels,
            plant.joint_names,
        )
    net, _ = config.network_and_params()
    feature = getattr(getattr(net, "config", None), "position_feature", True)
    out += exp1_seed_warnings(result.more, plant.joint_names)
    out += _supervisor_warnings(config, result)
    if any(x < 0 for x in imp["l2"]):
        rates = rate_check.faster_rates(config, plant)
        out += warnings.worse_than_pd_warnings(
            imp, plant.joint_names, feature, config.controller.form, rates
        )
    return out


def exp1_seed_warnings(more, joints) -> list[str]:
    """What the other references show that the scenario's does not: a controller that
    diverged there, joints where the adaptive controller is worse than PD there."""
    if not more:
        return []
    out = []
    lost = {s: g for s, *g in zip(more["seeds"], *more["diverged"].values(), strict=True)}
    names = list(more["diverged"])
    for seed, flags in lost.items():
        if any(flags):
            which = ", ".join(n for n, f in zip(names, flags, strict=True) if f)
            out.append(
                f"at reference seed {seed} {which} diverged (left run.divergence_bound): "
                "that reference is left out of the spread"
            )
    worse = {
        seed: [j for j, x in zip(joints, imp, strict=True) if x < 0]
        for seed, imp in zip(more["seeds"], more["l2_improvement_percent"], strict=True)
        if not any(lost[seed])
    }
    worse = {seed: js for seed, js in worse.items() if js}
    if worse:
        out.append(
            "the adaptive controller is worse than PD at other references: "
            + "; ".join(f"seed {seed} on {', '.join(js)}" for seed, js in worse.items())
        )
    return out


def _supervisor_warnings(config, result: Exp1) -> list[str]:
    """Where the supervisor took a controller over, at any reference."""
    c = config.controller
    if not c.supervisor:
        return []
    out = []
    for kind, fault in result.fault.items():
        if kind != "pd":
            out += warnings.supervisor_warnings(
                kind, fault, result.t, result.seeds, c.supervisor_bound, c.supervisor_limit_s
            )
    return out


def exp1_diverged(result: Exp1) -> tuple[str, ...]:
    """``'adaptive'`` where a controller diverged at the scenario's reference,
    ``'adaptive, reference seed 103'`` at another."""
    out = []
    for i, seed in enumerate(result.seeds):
        where = "" if i == 0 else f", reference seed {seed}"
        out += [f"{k}{where}" for k, g in result.diverged.items() if g[i]]
    return tuple(out)


def baxter_exp1(config, out: Path) -> ProtocolResult:
    """The protocol: measure, warn, report (``table.md``'s lines, ``metrics.json``,
    ``tracking.png``)."""
    result = measure_exp1(config)
    metrics, lines = report.exp1_report(config, result, out)
    return ProtocolResult(
        metrics, lines, tuple(exp1_warnings(result, config)), exp1_diverged(result)
    )
