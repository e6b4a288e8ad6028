"""The experiments' tables and their numbers: spreads over seeds, improvements over a
baseline, Markdown rows, and the warnings a run's saturation calls for."""

from __future__ import annotations

import numpy as np

SATURATED_WARNING = 0.5  # of the ticks


def saturated_fraction(logs) -> np.ndarray:
    """Per rollout, the fraction of ticks whose command was clipped to a limit."""
    return np.mean(np.asarray(logs.saturated) != 0, axis=-1)


def saturation_warnings(frac, labels) -> list[str]:
    """A warning for each rollout whose command sat at a limit on most ticks."""
    return [
        f"{label}: the command was at a position or rate limit on {100 * f:.0f} % of the "
        "ticks; the gains are too strong for this arm (lower controller.k2 for PD, "
        "controller.ks or law.P for the adaptive controller)"
        for label, f in zip(labels, frac, strict=True)
        if f > SATURATED_WARNING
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
    return lines + [
        f"| {s} | {spread_cells(more[s]['frobenius_spread'], 2)} |" for s in ("I", "II")
    ]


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
