"""The comparison's results as text and figures: the tables (:func:`lines`), the
attribution of the paper's controller's error to its parts, the ILC table, the runs
that diverged and the error-per-second figure. Nothing here runs a rollout."""

from __future__ import annotations

import math
from pathlib import Path

import jax
import numpy as np

from nacjax.compare.grid import GRID_POINTS, GRID_SPAN, GROWTH_CAP, MARGIN, RUNAWAY, TIE

# the peers that differ from the paper's controller in one part, for the attribution
PARTS = (
    ("basis", "slotine-li", "the rigid-body regressor in the network's place"),
    ("law", "neural-fly", "Neural-Fly's covariance law on the same frozen regressor"),
    ("form", "paper-desired", "the regressor along the reference"),
    ("rate", "paper-online", "online backpropagation every 20 s"),
    ("rate and targets", "dmrac", "retraining every 1 s on the adaptive element's output"),
    ("training", "paper-closed-loop", "the regressor trained through the closed loop"),
)


def knobs_text(r) -> str:
    """The chosen knob values, and where the rule failed for a method (a choice still at
    its line's edge after the growth cap or the budget, or never searched): which knob
    and why."""
    chosen = ", ".join(f"{f} = {v:.3g}" for f, v in r.get("tuned", {}).items())
    failed = r.get("tuning", {}).get("failed", {})
    if failed:
        chosen += " (the rule failed: " + "; ".join(f"{f} {w}" for f, w in failed.items()) + ")"
    return chosen


def row_name(name: str, r) -> str:
    """``name``, with `` (the rule failed)`` where its tuning did not bracket a knob."""
    return name + (" (the rule failed)" if r.get("tuning", {}).get("failed") else "")


def effort_cells(x) -> str:
    """``command − reference RMS | command-rate RMS | % of ticks at a limit (position,
    rate)`` of a held-out row's medians (``diverged`` where every run did)."""
    e = x.get("effort") or {}
    if e.get("command_rms") is None:
        return "diverged | diverged | diverged"
    return (
        f"{e['command_rms']:.3f} | {e['rate_rms']:.3f} | {100 * e['at_limit']:.2f} "
        f"({100 * e['at_position_limit']:.2f}, {100 * e['at_rate_limit']:.2f})"
    )


EFFORT_HEAD = "θ_m − θ_d RMS, rad | command rate RMS, rad/s | ticks at a limit, % (position, rate)"


def cell(xs, gone, digits=3) -> str:
    """The median (min…max) of the runs that did not diverge, and how many did."""
    kept = [x for x, g in zip(xs, gone, strict=True) if not g]
    if not kept:
        return "diverged"
    text = f"{np.median(kept):.{digits}f} ({min(kept):.{digits}f}…{max(kept):.{digits}f})"
    return text + (f", {sum(gone)} diverged" if any(gone) else "")


def final(r, cond, label="tuned") -> float:
    """The last window's median error over the held-out references that did not
    diverge (``inf``: every one did)."""
    x = r["conditions"][cond][label]
    kept = [v for v, g in zip(x["last_window"], x["diverged"], strict=True) if not g]
    return float(np.median(kept)) if kept else math.inf


def _head(config, conditions, results, whole, last) -> list[str]:
    c = config.compare
    lines = [
        f"# {config.name}",
        "",
        "Tracking error on held-out references "
        f"{', '.join(str(int(s)) for s in c.heldout_seeds)} (Frobenius norm over all joints, "
        f"rad, at {config.run.metric_hz:g} Hz): median (min…max) over the references, over "
        f"the whole {whole} run and its {last}; effort over the whole run: the command "
        "θ_m − θ_d RMS (rad, over ticks and joints), the command's rate RMS (rad/s) and "
        "the ticks at a limit (the command clipped to a joint's range or to its largest "
        "step per tick, %). Tuned: every knob of a method by the rule of `rule.json`, "
        "written before any held-out run: coordinate-wise, each knob on a line of "
        f"{GRID_POINTS} values around its current best (log knobs: ×{GRID_SPAN:g} at "
        f"first), grown by {GRID_POINTS} values past an edge choice (at most "
        f"{GROWTH_CAP} times) until the choice is interior, the step then halved, in "
        f"{c.tune_sweeps} sweeps within {c.tune_budget} batches of training rollouts; "
        "the choice the lowest median whole-run error over the conditions on training "
        f"references {', '.join(str(int(s)) for s in c.train_seeds)} among the values "
        f"that diverge on none of them and keep a gain margin of {MARGIN:g} (no value within "
        f"×{MARGIN:g} on the knob's unsafe side ran away: diverged, or scored above "
        f"{RUNAWAY:g}× the line's lowest; within {100 * TIE:g} % of the lowest: tied, the "
        "one nearest the current best chosen).",
        "",
        f"## Summary: the {last}, tuned (median over the held-out references, rad)",
        "",
        "| method | " + " | ".join(conditions) + " |",
        "|---|" + "---|" * len(conditions),
    ]
    for name, r in results.items():
        cells = [
            f"{final(r, c):.3f}" if np.isfinite(final(r, c)) else "diverged" for c in conditions
        ]
        lines.append(f"| {row_name(name, r)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Effort, tuned (median over the held-out references): θ_m − θ_d RMS rad / "
        "command rate RMS rad/s / ticks at a limit %",
        "",
        "| method | " + " | ".join(conditions) + " |",
        "|---|" + "---|" * len(conditions),
    ]
    for name, r in results.items():
        cells = [
            " / ".join(effort_cells(r["conditions"][c]["tuned"]).split(" | ")) for c in conditions
        ]
        lines.append(f"| {row_name(name, r)} | " + " | ".join(cells) + " |")
    return lines


def _condition(results, cond, last) -> list[str]:
    pd = results.get("pd", {}).get("conditions", {}).get(cond, {}).get("default")
    lines = [
        "",
        f"## {cond}",
        "",
        f"| method | default: whole run | default: {last} | tuned: whole run | "
        f"tuned: {last} | whole run below PD % (tuned) | tuned: {EFFORT_HEAD} | "
        "knobs (tuned) |",
        "|---|---|---|---|---|---|---|---|---|---|",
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
        lines.append(
            f"| {name} | {cell(d['frobenius'], d['diverged'])} | "
            f"{cell(d['last_window'], d['diverged'])} | "
            f"{cell(t['frobenius'], t['diverged'])} | "
            f"{cell(t['last_window'], t['diverged'])} | {vs} | {effort_cells(t)} | "
            f"{knobs_text(r)} |"
        )
    return lines


def _compute(results) -> list[str]:
    lines = [
        "",
        "## Compute",
        "",
        "One compiled program per method, each batch of its tuning and its held-out runs "
        f"one call of it (one shape), on {jax.devices()[0].platform} (rollouts: all, "
        "padding included; µs per rollout and tick: the run's time, without building "
        "and compiling, over rollouts × ticks):",
        "",
        "| method | rollouts | of them training (batches) | µs per rollout-tick | run s "
        "| build + compile s |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines.append(
            f"| {name} | {r['rollouts']} | {r['train_rollouts']} "
            f"({r['tuning']['batches_used']}) | {r['us_per_rollout_tick']:.1f} | "
            f"{r['run_s']:.1f} | {r['compile_s']:.1f} |"
        )
    lines += ["", "Methods:", ""]
    return lines + [f"- **{name}**: {r['about']}" for name, r in results.items()]


def tables(config, results, conditions) -> list[str]:
    """The one-run methods' tables: the summary, each condition's, the compute."""
    (a, b), (w, _) = config.windows()
    whole, last = f"{b - a:g} s", f"last {b - w:g} s"
    lines = _head(config, conditions, results, whole, last)
    for cond in conditions:
        lines += _condition(results, cond, last)
    return lines + _compute(results)


def attribution_lines(config, results, conditions) -> list[str]:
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
        finals = {n: final(r, cond) for n, r in results.items()}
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


def ilc_lines(config, results, conditions, budget: int) -> list[str]:
    """The ILC methods' table: trial 1 (PD alone) and each method's last trial within
    the ``budget`` of runs per reference, default and tuned gain."""
    lines = [
        "",
        "## Iterative learning control: the reference repeated",
        "",
        f"Trials of {config.run.window_s:g} s from rest on the same reference and condition; "
        "the PD baseline plus the learned command. Every method gets the same budget: "
        f"{budget} runs of the loop per reference, probe trials counted (P-type learns "
        "from each trial; gradient ILC spends two probe trials on each update). Frobenius "
        "norm of a trial's error (rad), median over the held-out references: trial 1 "
        "(PD alone) and the method's last trial with the default and the tuned gain (its "
        "training rollouts: every trial and probe trial of the gains it tried); the effort "
        "of the tuned gain's last trial.",
        "",
        "| method | condition | trial 1 | default: last trial | tuned: last trial "
        f"| tuned, last trial: {EFFORT_HEAD} | gain (tuned) | trials (runs) | training rollouts |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        runs = r.get("runs", "not counted")
        for cond in conditions:
            d, t = r["conditions"][cond]["default"], r["conditions"][cond]["tuned"]
            first = np.median(d["per_trial"][0])
            cells = [cell(x["per_trial"][-1], x["diverged"]) for x in (d, t)]
            lines.append(
                f"| {name} | {cond} | {first:.3f} | {cells[0]} | {cells[1]} | "
                f"{effort_cells(t)} | {knobs_text(r)} | {r['trials']} ({runs}) | "
                f"{r['train_rollouts']} |"
            )
    return lines


def tuning_lines(groups: dict) -> list[str]:
    """Every tuned method's knobs, default and chosen, the status of each at its last
    visit (``interior``, or why the rule failed) and the training budget it used."""
    lines = [
        "",
        "## Tuning (the rule: `rule.json`)",
        "",
        "| method | knob | default | tuned | status | batches | training rollouts |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in groups.items():
        t = r.get("tuning", {})
        for f, v in r.get("tuned", {}).items():
            lines.append(
                f"| {name} | {f} | {r['default'][f]:.3g} | {v:.3g} | {t['status'][f]} | "
                f"{t['batches_used']} | {r['train_rollouts']} |"
            )
    return lines


def lines(config, results, learned, left_out, conditions, budget: int, tuned_on=None) -> list[str]:
    """``table.md``: the one-run methods' tables, the methods left out on this arm, the
    attribution, and the ILC methods' table (``budget`` runs per reference and gain);
    ``tuned_on``: the conditions the tuning saw (``None``: all), the rest unseen."""
    tuned_on = list(conditions) if tuned_on is None else list(tuned_on)
    out = tables(config, results, conditions)
    unseen = [c for c in conditions if c not in tuned_on]
    if unseen:
        out += [
            "",
            f"Unseen conditions (held-out references only, at the values tuned on the "
            f"others; no tuning or training saw them): {', '.join(unseen)}.",
        ]
    for m in left_out:
        out += [
            "",
            f"Left out: {m.name} (its network is trained from {m.network_for}; this arm's "
            f"is {config.controller.network}).",
        ]
    out += attribution_lines(config, results, conditions)
    out += ilc_lines(config, learned, tuned_on, budget) if learned else []
    return out + tuning_lines({**results, **learned})


def diverged_runs(results, learned) -> list[str]:
    """``'method, condition (default|tuned)'`` of every row with a diverged run."""
    return [
        f"{n}, {c} ({label})"
        for group in (results, learned)
        for n, r in group.items()
        for c, x in r["conditions"].items()
        for label in ("default", "tuned")
        if any(x[label]["diverged"])
    ]


def figure(path: Path, results, cond: str) -> None:
    """``‖e‖`` over each second per method (tuned, median over held-out references)."""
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
