"""The paper's protocols: how a scenario's rollouts are run and what is written.

Each protocol is a function ``(config, out, progress) -> (metrics, table lines)``
that runs the scenario's rollouts (both systems, or PD against the adaptive
controller), writes its figures to ``out`` and returns the numbers of its tables.
Scenarios are tied to their protocol in :mod:`nacjax.experiments.registrations`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from nacjax import networks
from nacjax.controllers.supervisor import takeover
from nacjax.experiments import tables
from nacjax.feedforward import feedforward_error
from nacjax.metrics import (
    at_window_ends,
    block_window_frobenius,
    per_joint_norms,
    window_frobenius,
)
from nacjax.scenario import rate_check
from nacjax.scenario.common import diverged, index_tree
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.program import batch_inputs, program, run_configs
from nacjax.scenario.results import ProtocolResult


def _say(progress, msg):
    if progress:
        print(msg, flush=True)


def _arm(config, plant, shipped: str) -> str:
    """The arm's name for a figure title: the scenario's, or the model file's."""
    return Path(plant.path).stem if config.plant.model else shipped


def _timed_run(configs, progress, label):
    t0 = time.perf_counter()
    _say(progress, f"{label}: compiling and running {len(configs)} rollout(s) …")
    plant, carry, logs, updates = run_configs(configs, progress)
    jax.block_until_ready(logs)
    _say(progress, f"{label}: done in {time.perf_counter() - t0:.1f} s")
    return plant, carry, logs, updates, time.perf_counter() - t0


def _update_rows(updates, i, control_hz):
    if updates is None:
        return []
    u = jax.tree_util.tree_map(np.asarray, index_tree(updates, i))
    rows = []
    for j in np.flatnonzero(u.due):
        rows.append(
            {
                "start_s": float(u.tick[j]) / control_hz,
                "mse_before": float(u.mse_before[j]),
                "mse_after": float(u.mse_after[j]),
                "accepted": bool(u.accepted[j]),
                "samples": int(u.samples[j]),
                "slope_change": float(u.slope_change[j]),
            }
        )
    return rows


def _seed_configs(config) -> list:
    """``config`` and the same protocol on each of its ``reference.more_seeds``."""
    more = config.reference.other_seeds()
    return [config] + [with_overrides(config, {"reference.seed": s}) for s in more]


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


def run_two_systems(config, progress=True) -> TwoSystems:
    """Systems I (``online_learning``) and II (not) of ``config``, in one batch, with
    the same pair on each of the reference's ``more_seeds`` (their windows' Frobenius
    norms in ``more``: per system, a list over seeds)."""
    seeds = _seed_configs(config)
    configs = [
        with_overrides(c, {"schedule.online_learning": on}) for c in seeds for on in (True, False)
    ]
    plant, carry, logs, updates, wall = _timed_run(configs, progress, config.name)
    t = np.asarray(logs.t[0])
    e = np.asarray(logs.e)
    ts, _ = config.samples(t, e[0])
    es = [config.samples(t, e[i])[1] for i in range(len(configs))]
    windows = config.windows()
    systems = {}
    saturated = tables.saturated_fraction(logs)
    torque = tables.torque_limited_fraction(logs, plant)
    for i, label in enumerate(("I", "II")):
        sel = [(ts >= a) & (ts < b) for a, b in windows]
        systems[label] = {
            "frobenius": window_frobenius(ts, es[i], windows),
            "mean_abs": [float(np.mean(np.abs(es[i][m]))) if m.any() else 0.0 for m in sel],
            "max_abs": [float(np.max(np.abs(es[i][m]))) if m.any() else 0.0 for m in sel],
            "diverged": diverged(es[i], config.run.divergence_bound),
            "a_norm_end": float(np.asarray(logs.a_norm)[i, -1]),
            "updates": _update_rows(updates, i, config.run.control_hz),
            "saturated_fraction": float(saturated[i]),
            "supervisor_s": takeover(np.asarray(logs.fault[i]), t),
        }
        if torque is not None:
            systems[label]["torque_limited_fraction"] = torque[i].tolist()
    ff = _learned_feedforward(config, configs, plant, carry)
    for i, label in enumerate(("I", "II")):
        systems[label]["feedforward"] = (
            None
            if ff is None
            else {
                "window": ff["window"],
                "error": ff["error"][i],
                "ratio": ff["ratio"][i],
            }
        )
    more = None
    if len(seeds) > 1:
        more = {"seeds": [int(c.reference.seed) for c in seeds[1:]]}
        for k, label in enumerate(("I", "II")):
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
    return TwoSystems(plant, t, e[:2], windows, systems, wall, more)


def _learned_feedforward(config, configs, plant, carry) -> dict | None:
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


def _system_warnings(systems, joints) -> list[str]:
    labels = ("system I", "system II")
    frac = [systems[s]["saturated_fraction"] for s in ("I", "II")]
    out = tables.saturation_warnings(frac, labels)
    for s, label in zip(("I", "II"), labels, strict=True):
        when = systems[s].get("supervisor_s")
        if when is not None:
            out.append(
                f"{label}: the supervisor handed over to PD at t = {when:.2f} s; its numbers "
                "from then are PD's, with â reset"
            )
    if "torque_limited_fraction" in systems["I"]:
        torque = [systems[s]["torque_limited_fraction"] for s in ("I", "II")]
        out += tables.torque_warnings(torque, labels, joints)
    return out


def _two_systems_result(metrics, lines, plant) -> ProtocolResult:
    """The record of a two-systems protocol: its warnings, and the systems that diverged
    at the scenario's reference or at one of the other seeds."""
    systems, more = metrics["systems"], metrics.get("more_seeds")
    gone = [s for s in ("I", "II") if systems[s]["diverged"]]
    if more:
        gone += [
            f"{s}, reference seed {seed}"
            for s in ("I", "II")
            for seed, d in zip(more["seeds"], more[s]["diverged"], strict=True)
            if d
        ]
    warnings = tuple(_system_warnings(systems, plant.joint_names))
    return ProtocolResult(metrics, lines, warnings, tuple(gone))


def pendulum_friction(config, out: Path, progress):
    from nacjax.plotting import error_figure

    plant, t, e, windows, systems, wall, more = run_two_systems(config, progress)
    metrics = {"windows": windows, "systems": systems, "more_seeds": more, "wall_s": wall}
    lines = [f"# {config.name}", ""]
    lines += tables.window_table(
        "Mean absolute tracking error (rad) per window, systems I (online learning) and II (none):",
        windows,
        systems,
        "mean_abs",
        4,
    )
    lines += [""] + tables.window_table(
        "Frobenius norm per window (rad):", windows, systems, "frobenius", 3
    )
    error_figure(
        out / "tracking_error.png",
        t,
        {"I: online learning": e[0], "II: no online learning": e[1]},
        list(plant.joint_names),
        f"{_arm(config, plant, 'Pendulum')}: absolute tracking error (t < 2 s not shown)",
        t_min=2.0,
        events={
            "friction": config.plant.friction_switch_s,
            "adapt": config.law.adapt_on_s,
            **{
                f"u{j + 1}": u["start_s"] + config.schedule.latency_s
                for j, u in enumerate(systems["I"]["updates"][:3])
            },
        },
        log_y=True,
    )
    return _two_systems_result(metrics, lines, plant)


def baxter_exp2(config, out: Path, progress):
    from nacjax.plotting import error_figure

    plant, t, e, windows, systems, wall, more = run_two_systems(config, progress)
    metrics = {"joints": list(plant.joint_names), "windows": windows, "systems": systems}
    metrics["more_seeds"] = more
    metrics["wall_s"] = wall
    lines = [f"# {config.name}", ""]
    lines += tables.window_table(
        f"Frobenius norm of the {plant.n_joints}-joint tracking error (rad) per window:",
        windows,
        systems,
        "frobenius",
        3,
    )
    lines += tables.more_seeds_table(windows, more)
    lines += tables.feedforward_rows(systems, more)
    error_figure(
        out / "tracking_error.png",
        t,
        {"I: online learning": e[0], "II: no online learning": e[1]},
        list(plant.joint_names),
        f"{_arm(config, plant, 'Baxter')}, {config.plant.payload_kg:g} kg payload: "
        "absolute tracking error",
        events={"payload": config.plant.payload_s, "adapt": config.law.adapt_on_s},
    )
    return _two_systems_result(metrics, lines, plant)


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


def _exp1_diverged(gone: dict, seeds) -> tuple[str, ...]:
    """``'adaptive'`` where a controller diverged at the scenario's reference,
    ``'adaptive, reference seed 103'`` at another."""
    out = []
    for i, c in enumerate(seeds):
        where = "" if i == 0 else f", reference seed {int(c.reference.seed)}"
        out += [f"{k}{where}" for k, g in gone.items() if g[i]]
    return tuple(out)


def _exp1_seed_warnings(more, joints) -> list[str]:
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


def _supervisor_warnings(config, runs, seeds, t) -> list[str]:
    """Where the supervisor took a controller over, at any reference (exp1's runs)."""
    c = config.controller
    if not c.supervisor:
        return []
    ids = [int(x.reference.seed) for x in seeds]
    out = []
    for kind, (logs, _) in runs.items():
        if kind != "pd":
            out += tables.supervisor_warnings(
                kind, logs.fault, t, ids, c.supervisor_bound, c.supervisor_limit_s
            )
    return out


def baxter_exp1(config, out: Path, progress):
    from nacjax.plotting import tracking_figure

    seeds = _seed_configs(config)
    kinds = {"pd": {"controller.kind": "pd"}, "adaptive": {"controller.kind": "adaptive"}}
    if config.plant.model and config.controller.network != networks.EXACT:
        # on an arm of one's own, the bound of any network beside the network's row
        kinds["exact"] = {"controller.kind": "adaptive", "controller.network": networks.EXACT}
    runs = {}
    for kind, fields in kinds.items():
        cs = [with_overrides(c, fields) for c in seeds]
        plant, _, logs, _, wall = _timed_run(cs, progress, f"{config.name} {kind}")
        runs[kind] = (logs, wall)
    t = np.asarray(runs["pd"][0].t[0])
    controllers, norms = {}, {}
    gone = {}  # kind -> diverged at each reference (the scenario's first)
    for kind, (logs, wall) in runs.items():
        e = np.asarray(logs.e)
        samples = [config.samples(t, e[i]) for i in range(len(seeds))]
        ts, es = samples[0]
        norms[kind] = [per_joint_norms(x[1]) for x in samples]
        gone[kind] = [diverged(x[1], config.run.divergence_bound) for x in samples]
        controllers[kind] = {
            **norms[kind][0],
            "diverged": gone[kind][0],
            "saturated_fraction": float(tables.saturated_fraction(logs)[0]),
            "wall_s": wall,
        }
        torque = tables.torque_limited_fraction(logs, plant)
        if torque is not None:
            controllers[kind]["torque_limited_fraction"] = torque[0].tolist()
    imp = {
        k: tables.improvement(controllers["pd"][k], controllers["adaptive"][k])
        for k in ("l2", "linf")
    }
    if "exact" in controllers:
        imp["exact_l2"] = tables.improvement(controllers["pd"]["l2"], controllers["exact"]["l2"])
    metrics = {
        "joints": list(plant.joint_names),
        "controllers": controllers,
        "improvement_percent": imp,
        "samples": int(len(ts)),
        "more_seeds": None,
    }
    if len(seeds) > 1:
        per_seed = [
            tables.improvement(norms["pd"][i]["l2"], norms["adaptive"][i]["l2"])
            for i in range(1, len(seeds))
        ]
        rows = [[*x, float(np.nanmean(x))] for x in per_seed]  # joints, then the mean
        # a reference where a controller diverged is named, not averaged into the spread
        kept = [r for i, r in enumerate(rows, 1) if not any(g[i] for g in gone.values())]
        metrics["more_seeds"] = {
            "seeds": [int(c.reference.seed) for c in seeds[1:]],
            "pd_l2": [n["l2"] for n in norms["pd"][1:]],
            "adaptive_l2": [n["l2"] for n in norms["adaptive"][1:]],
            "l2_improvement_percent": per_seed,
            "l2_improvement_spread": tables.spread(kept) if kept else None,
            "diverged": {k: g[1:] for k, g in gone.items()},
        }
    metrics["feedforward"] = _feedforward(config, seeds, plant)
    labels = [{"pd": "PD", "exact": "exact model"}.get(k, k) for k in runs]
    warnings = tables.saturation_warnings(
        [controllers[k]["saturated_fraction"] for k in runs], labels
    )
    warnings += tables.torque_limit_note(plant)
    if "torque_limited_fraction" in controllers["pd"]:
        warnings += tables.torque_warnings(
            [controllers[k]["torque_limited_fraction"] for k in runs], labels, plant.joint_names
        )
    net, _ = config.network_and_params()
    feature = getattr(getattr(net, "config", None), "position_feature", True)
    warnings += _exp1_seed_warnings(metrics["more_seeds"], plant.joint_names)
    warnings += _supervisor_warnings(config, runs, seeds, t)
    if any(x < 0 for x in imp["l2"]):
        rates = rate_check.faster_rates(config, plant)
        warnings += tables.worse_than_pd_warnings(
            imp, plant.joint_names, feature, config.controller.form, rates
        )
    lines = tables.exp1_lines(
        config.name, plant.joint_names, controllers, imp, len(ts), config.run.metric_hz
    )
    lines += tables.feedforward_table(metrics["feedforward"], plant.joint_names)
    lines += tables.exp1_more_seeds_lines(metrics["more_seeds"], plant.joint_names)
    logs_pd, logs_ad = runs["pd"][0], runs["adaptive"][0]
    tracking_figure(
        out / "tracking.png",
        t,
        np.asarray(logs_pd.q_d[0]),
        {"PD": np.asarray(logs_pd.q[0]), "adaptive": np.asarray(logs_ad.q[0])},
        [j for j in (0, 2, 4) if j < plant.n_joints],
        list(plant.joint_names),
        f"{_arm(config, plant, 'Baxter')}: unseen sinusoid, PD baseline against the adaptive "
        "controller",
    )
    return ProtocolResult(metrics, lines, tuple(warnings), _exp1_diverged(gone, seeds))


def baxter_soak(config, out: Path, progress):
    from nacjax.plotting import soak_figure

    t0 = time.perf_counter()
    _say(progress, f"{config.name}: compiling and running {config.run.duration_s:g} s …")
    plant, _, fn = program(config, log="blocks", progress=progress)
    inputs, schedule = batch_inputs([config])
    _, blocks, updates = fn(inputs, schedule)
    blocks = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], blocks)
    updates = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], updates)
    wall = time.perf_counter() - t0
    _say(progress, f"{config.name}: done in {wall:.1f} s")
    windows = config.windows()
    times, masses = config.payload_schedule()
    e_max = float(np.max(blocks.e_abs_max))
    due = updates.due
    metrics = {
        "joints": list(plant.joint_names),
        "windows": windows,
        "law": config.law.modifications or "paper",
        "frobenius": block_window_frobenius(blocks.e_sq, config.schedule.block_s, windows),
        "a_norm": at_window_ends(blocks.a_norm, config.schedule.block_s, windows),
        "regressor_norm": at_window_ends(updates.regressor_norm, config.schedule.block_s, windows),
        "payload_events": {"time_s": times.tolist(), "mass_kg": masses.tolist()},
        "max_abs_error": e_max,
        "diverged": (not bool(np.all(blocks.finite))) or e_max > config.run.divergence_bound,
        "updates": {
            "run": int(due.sum()),
            "accepted": int((updates.accepted & due).sum()),
            "weight_change": updates.weight_change[due].tolist(),
        },
        "wall_s": wall,
    }
    f = metrics["frobenius"]
    lines = [
        f"# {config.name} ({metrics['law']} law, {config.run.duration_s / 60:.1f} min)",
        "",
        f"Frobenius error per {config.run.window_s:g} s window: first {f[0]:.2f}, "
        f"median {np.median(f):.2f}, max {max(f):.2f}, last {f[-1]:.2f} rad; "
        f"‖â‖ {metrics['a_norm'][0]:.3f} → {metrics['a_norm'][-1]:.3f}; regressor weight norm "
        f"{metrics['regressor_norm'][0]:.2f} → {metrics['regressor_norm'][-1]:.2f}; "
        f"updates {metrics['updates']['accepted']}/{metrics['updates']['run']} accepted.",
    ]
    soak_figure(out / "soak.png", {metrics["law"]: metrics}, config.name)
    return ProtocolResult(metrics, lines, diverged=(config.name,) if metrics["diverged"] else ())
