"""The paper's protocols reported: each measured result turned into the numbers of
``metrics.json``, the lines of ``table.md`` and its figures (drawn by
:mod:`nacjax.plotting`, imported when a figure is drawn). Each ``*_report`` returns
``(metrics, lines)``; the warnings and the diverged runs are the protocol's own
(:class:`~nacjax.scenario.results.ProtocolResult` adds them to both)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nacjax.experiments import tables

TWO_SYSTEMS = {"I: online learning": 0, "II: no online learning": 1}  # label -> rollout


def arm_name(config, plant, shipped: str) -> str:
    """The arm's name for a figure title: the scenario's, or the model file's."""
    return Path(plant.path).stem if config.plant.model else shipped


def pendulum_report(config, result, out: Path) -> tuple[dict, list[str]]:
    """``pendulum-friction``: mean absolute error and Frobenius norm per window of
    systems I and II, and ``tracking_error.png`` (log scale, the events marked)."""
    from nacjax.plotting import error_figure

    plant, t, e, windows, systems, wall, more = result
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
        {label: e[i] for label, i in TWO_SYSTEMS.items()},
        list(plant.joint_names),
        f"{arm_name(config, plant, 'Pendulum')}: absolute tracking error (t < 2 s not shown)",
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
    return metrics, lines


def exp2_report(config, result, out: Path) -> tuple[dict, list[str]]:
    """``baxter-exp2``: the Frobenius norm per window of systems I and II, the same over
    the other references, the learned networks' feedforward error, and
    ``tracking_error.png``."""
    from nacjax.plotting import error_figure

    plant, t, e, windows, systems, wall, more = result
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
        {label: e[i] for label, i in TWO_SYSTEMS.items()},
        list(plant.joint_names),
        f"{arm_name(config, plant, 'Baxter')}, {config.plant.payload_kg:g} kg payload: "
        "absolute tracking error",
        events={"payload": config.plant.payload_s, "adapt": config.law.adapt_on_s},
    )
    return metrics, lines


def exp1_report(config, result, out: Path) -> tuple[dict, list[str]]:
    """``baxter-exp1``: per-joint norms of each controller and the improvement over PD,
    the feedforward error, the other references' spread, and ``tracking.png`` (joints
    1, 3, 5: desired, PD and adaptive)."""
    from nacjax.plotting import tracking_figure

    plant, joints = result.plant, result.plant.joint_names
    metrics = {
        "joints": list(joints),
        "controllers": result.controllers,
        "improvement_percent": result.improvement,
        "samples": result.samples,
        "more_seeds": result.more,
        "feedforward": result.feedforward,
    }
    lines = tables.exp1_lines(
        config.name,
        joints,
        result.controllers,
        result.improvement,
        result.samples,
        config.run.metric_hz,
    )
    lines += tables.feedforward_table(result.feedforward, joints)
    lines += tables.exp1_more_seeds_lines(result.more, joints)
    tracking_figure(
        out / "tracking.png",
        result.t,
        result.q_d,
        {"PD": result.q["pd"], "adaptive": result.q["adaptive"]},
        [j for j in (0, 2, 4) if j < plant.n_joints],
        list(joints),
        f"{arm_name(config, plant, 'Baxter')}: unseen sinusoid, PD baseline against the "
        "adaptive controller",
    )
    return metrics, lines


def soak_metrics(result) -> dict:
    """``baxter-soak``'s ``metrics.json`` (also what :func:`nacjax.plotting.soak_figure`
    reads, one per law)."""
    return {
        "joints": result.joints,
        "windows": result.windows,
        "law": result.law,
        "frobenius": result.frobenius,
        "a_norm": result.a_norm,
        "regressor_norm": result.regressor_norm,
        "payload_events": {
            "time_s": result.payload_times.tolist(),
            "mass_kg": result.payload_masses.tolist(),
        },
        "max_abs_error": result.max_abs_error,
        "diverged": result.diverged,
        "updates": {
            "run": result.updates_run,
            "accepted": result.updates_accepted,
            "weight_change": result.weight_change,
        },
        "wall_s": result.wall,
    }


def soak_report(config, result, out: Path) -> tuple[dict, list[str]]:
    """``baxter-soak``: one line (the error per window's first, median, max and last,
    ``‖â‖`` and the regressor's norm from first to last window, the updates accepted)
    and ``soak.png``."""
    from nacjax.plotting import soak_figure

    metrics = soak_metrics(result)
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
    return metrics, lines
