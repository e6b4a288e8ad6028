"""The experiments' tables and their numbers: spreads over seeds, improvements over a
baseline, Markdown rows."""

from __future__ import annotations

import numpy as np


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
