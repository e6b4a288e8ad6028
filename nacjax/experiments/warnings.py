"""The warnings a run's numbers call for, one sentence each: a command that sat at its
limits, a servo torque at its force range, a supervisor that took over, an adaptive
controller worse than PD (and which part holds it back)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nacjax.controllers.supervisor import takeover

SATURATED_WARNING = 0.5  # of the ticks
TORQUE_WARNING = 0.1  # of the ticks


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
