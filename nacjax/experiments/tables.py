"""The experiments' tables and their numbers: spreads over seeds, improvements over a
baseline, Markdown rows, and the warnings a run's saturation calls for."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SATURATED_WARNING = 0.5  # of the ticks
TORQUE_WARNING = 0.1  # of the ticks


def saturated_fraction(logs) -> np.ndarray:
    """Per rollout, the fraction of ticks whose command was clipped to a limit."""
    return np.mean(np.asarray(logs.saturated) != 0, axis=-1)


def torque_limited_fraction(logs, plant) -> np.ndarray | None:
    """Per rollout and joint ``(B, n)``, the fraction of ticks on which the servo's torque
    ``K_p (θ_m − θ) − K_d θ̇`` at the tick's start lay at or beyond its force range;
    ``None`` where no actuator has one, or where a drive stands between the command and
    the spring (the motor is not the command there)."""
    lo, hi = np.asarray(plant.torque_range, np.float64).T
    if plant.drive is not None or not np.isfinite(np.r_[lo, hi]).any():
        return None
    kp, kd = np.asarray(plant.stiffness), np.asarray(plant.servo_damping)
    q, qd, u = (np.asarray(x, np.float64) for x in (logs.q, logs.qd, logs.theta_m))
    tau = kp * (u - q) - kd * qd
    return np.mean((tau <= lo) | (tau >= hi), axis=-2)


def torque_warnings(frac, labels, joints) -> list[str]:
    """A warning for each rollout whose servo torque was at a limit on many ticks, naming
    every joint that was."""
    out = []
    for label, f in zip(labels, frac, strict=True):
        hit = [j for j in np.argsort(f)[::-1] if f[j] > TORQUE_WARNING]
        if hit:
            which = ", ".join(f"{joints[j]} {100 * f[j]:.0f} %" for j in hit)
            out.append(
                f"{label}: the servo torque was at its limit on many ticks ({which}); the "
                "arm cannot follow this reference as fast as it asks (a slower reference: "
                "reference.*)"
            )
    return out


def torque_limit_note(plant) -> list[str]:
    """A line where a rigid arm's servos have no force range: its torque limits are not
    known, so no run can say when it would meet them."""
    if plant.kind != "servo" or plant.drive is not None:
        return []
    if np.isfinite(np.asarray(plant.torque_range, np.float64)).any():
        return []
    return [
        f"{Path(plant.path).name} gives no forcerange for its actuators: its servos' torque "
        "limits are unknown, and nothing here says when the real arm would meet them"
    ]


def supervisor_warnings(label: str, fault, t, seeds, bound: float, limit_s: float) -> list[str]:
    """A line for each reference (``seeds``; ``fault`` ``(B, T)`` at times ``t``) at which
    the supervisor took ``label`` over."""
    from nacjax.controllers.supervisor import takeover

    out = []
    for seed, f in zip(seeds, np.asarray(fault), strict=True):
        when = takeover(f, t)
        if when is not None:
            out.append(
                f"{label}: the supervisor handed over to PD at t = {when:.2f} s (reference seed "
                f"{seed}): |e| passed {bound:g} rad on a joint or the command sat at a limit "
                f"for {limit_s:g} s; its numbers from then are PD's, with â reset"
            )
    return out


def saturation_warnings(frac, labels) -> list[str]:
    """A warning for each rollout whose command sat at a limit on most ticks."""
    return [
        f"{label}: the command was at a position or rate limit on {100 * f:.0f} % of the "
        "ticks; the gains are too strong for this arm (lower controller.k2 for PD, "
        "controller.ks or law.P for the adaptive controller)"
        for label, f in zip(labels, frac, strict=True)
        if f > SATURATED_WARNING
    ]


def worse_than_pd_warnings(
    imp, joints, position_feature: bool, form: str = "paper", rates=()
) -> list[str]:
    """A warning naming the joints where the adaptive controller is worse than PD and,
    where the exact model ran beside it (``imp['exact_l2']``), which part holds it back:
    the form and rate (the exact model loses there too) or the network and its law.
    ``form``: the form in use (the other one is suggested); ``rates``: faster control
    rates the scenario takes and the sampled loop carries
    (:func:`~nacjax.scenario.rate_check.faster_rates`), the slowest suggested."""
    worse = [j for j, x in zip(joints, imp["l2"], strict=True) if x < 0]
    if not worse:
        return []
    head = f"the adaptive controller is worse than PD on {', '.join(worse)}"
    network = (
        "a more accurate network (nacjax train: more --epochs or --n-traj"
        + ("" if position_feature else ", --position-feature")
        + "), or a smaller law.P if â drifts (--set law.adapt_on_s=inf tells the law apart)"
    )
    other = "paper" if form == "desired" else "desired"
    named = "the paper's form" if other == "paper" else "the desired-compensation form"
    rate = (
        f"a faster rate (--set run.control_hz={rates[0]:g})"
        if len(rates)
        else "lower gains (no faster rate the model's timestep and the scenario's rates allow "
        "carries these)"
    )
    form_or_rate = f"{named} (--set controller.form={other}) or {rate}"
    exact = imp.get("exact_l2")
    if exact is None:
        return [f"{head}: try {form_or_rate}, {network}"]
    lost = [j for j, x in zip(joints, exact, strict=True) if x < 0]
    if lost:
        return [
            f"{head}; the exact model in the network's place loses to PD too on "
            f"{', '.join(lost)}: the form and the control rate hold it back, not the "
            f"network; try {form_or_rate}"
        ]
    return [
        f"{head}, where the exact model in its place beats PD: the network or its law "
        f"holds it back; try {network}"
    ]


def spread(rows) -> dict:
    """Median, min and max over rollouts (axis 0) of ``rows``, as lists."""
    rows = np.asarray(rows, np.float64)
    return {
        "median": np.median(rows, 0).tolist(),
        "min": rows.min(0).tolist(),
        "max": rows.max(0).tolist(),
    }


def spread_cells(spread: dict, digits: int) -> str:
    return " | ".join(
        f"{m:.{digits}f} ({lo:.{digits}f}…{hi:.{digits}f})"
        for m, lo, hi in zip(spread["median"], spread["min"], spread["max"], strict=True)
    )


def improvement(a, b):
    return [
        float(100.0 * (x - y) / x) if x > 0 else float("nan") for x, y in zip(a, b, strict=True)
    ]


def fmt(xs, p=4):
    return " | ".join(f"{x:.{p}f}" for x in xs)


def window_table(title: str, windows, systems, key: str, digits: int) -> list[str]:
    """A Markdown table of ``systems[s][key]`` per window for systems I and II."""
    lines = [
        title,
        "",
        "| system | " + " | ".join(f"[{a:g},{b:g}] s" for a, b in windows) + " |",
        "|---|" + "---|" * len(windows),
    ]
    return lines + [f"| {s} | {fmt(systems[s][key], digits)} |" for s in ("I", "II")]


def feedforward_rows(systems, more) -> list[str]:
    ff = {k: systems[k]["feedforward"] for k in ("I", "II")}
    if ff["I"] is None:
        return []
    a, b = ff["I"]["window"]
    lines = [
        "",
        f"Feedforward error in [{a:g},{b:g}] s of the network each system ends with (the "
        "regressor its slow updates left, its final â) against the exact model with the "
        "payload, RMS mean over joints (mrad), and the largest ratio to the needed correction:",
        "",
        "| system | error | ratio, max over joints |"
        + (" other seeds: error, median |" if more else ""),
        "|---|---|---|" + ("---|" if more else ""),
    ]
    for k in ("I", "II"):
        row = f"| {k} | {1e3 * np.mean(ff[k]['error']):.1f} | {max(ff[k]['ratio']):.2f} |"
        if more:
            row += f" {1e3 * np.median(np.mean(more[k]['feedforward_error'], axis=1)):.1f} |"
        lines.append(row)
    return lines


def more_seeds_table(windows, more) -> list[str]:
    """Systems I and II over the other reference seeds: median (min…max) per window."""
    if not more:
        return []
    seeds = ", ".join(str(s) for s in more["seeds"])
    lines = [
        "",
        f"The same over reference seeds {seeds}: median (min…max) per window (rad):",
        "",
        "| system | " + " | ".join(f"[{a:g},{b:g}] s" for a, b in windows) + " |",
        "|---|" + "---|" * len(windows),
    ]
    for s in ("I", "II"):
        lost = [str(x) for x, g in zip(more["seeds"], more[s]["diverged"], strict=True) if g]
        cells = more[s]["frobenius_spread"]
        row = spread_cells(cells, 2) if cells else " | ".join("—" for _ in windows)
        label = f"{s} (diverged at {', '.join(lost)}: not in the spread)" if lost else s
        lines.append(f"| {label} | {row} |")
    return lines


def feedforward_table(ff, joint_names) -> list[str]:
    if ff is None:
        return []
    ratio = np.asarray(ff["ratio"])
    return [
        "",
        "Feedforward error along the reference: the network's command against the exact "
        f"model's (RMS, mrad), as a ratio to the correction it must supply (seed {ff['seeds'][0]}; "
        "last row: the largest ratio over all the seeds):",
        "",
        "| | " + " | ".join(joint_names) + " |",
        "|---|" + "---|" * len(joint_names),
        "| network − exact | " + fmt(1e3 * np.asarray(ff["error"][0]), 1) + " |",
        "| exact − θ_d (needed) | " + fmt(1e3 * np.asarray(ff["needed"][0]), 1) + " |",
        "| ratio | " + fmt(ratio[0], 2) + " |",
        "| ratio, max over seeds | " + fmt(ratio.max(0), 2) + " |",
    ]


def exp1_lines(name, joints, controllers, imp, n_samples, metric_hz) -> list[str]:
    """baxter-exp1's per-joint table: PD, the adaptive controller and, where it ran, the
    exact model in the network's place (``controllers['exact']``)."""
    p, a = controllers["pd"], controllers["adaptive"]
    x = controllers.get("exact")
    head = "| joint | PD ℓ2 | PD ℓ∞ | adaptive ℓ2 | adaptive ℓ∞ | ℓ2 improvement % | ℓ∞ improvement % |"
    rule = "|---|---|---|---|---|---|---|"
    if x is not None:
        head += " exact model ℓ2 | exact ℓ2 improvement % |"
        rule += "---|---|"
    lines = [
        f"# {name}",
        "",
        f"Tracking error per joint over {n_samples} samples at {metric_hz:g} Hz (rad):",
        "",
        head,
        rule,
    ]
    for j, joint in enumerate(joints):
        row = (
            f"| {joint} | {p['l2'][j]:.4f} | {p['linf'][j]:.4f} | {a['l2'][j]:.4f} | "
            f"{a['linf'][j]:.4f} | {imp['l2'][j]:.1f} | {imp['linf'][j]:.1f} |"
        )
        if x is not None:
            row += f" {x['l2'][j]:.4f} | {imp['exact_l2'][j]:.1f} |"
        lines.append(row)
    mean = f"| mean | | | | | {np.nanmean(imp['l2']):.1f} | {np.nanmean(imp['linf']):.1f} |"
    if x is not None:
        mean += f" | {np.nanmean(imp['exact_l2']):.1f} |"
    lines.append(mean)
    return lines


def exp1_more_seeds_lines(more, joints) -> list[str]:
    """baxter-exp1's improvement over the other reference seeds (none: no lines)."""
    if not more:
        return []
    names = [*joints, "mean"]
    gone = more.get("diverged", {}).values()
    lost = [s for s, *g in zip(more["seeds"], *gone, strict=True) if any(g)]
    kept = [s for s in more["seeds"] if s not in lost]
    lines = [""]
    if kept:
        lines += [
            "ℓ2 improvement % over reference seeds "
            + ", ".join(str(s) for s in kept)
            + ": median (min…max):",
            "",
            "| " + " | ".join(names) + " |",
            "|" + "---|" * len(names),
            "| " + spread_cells(more["l2_improvement_spread"], 0) + " |",
        ]
    if lost:
        lines += [
            "",
            "Diverged at reference seeds "
            + ", ".join(str(s) for s in lost)
            + " (not in the spread).",
        ]
    return lines
