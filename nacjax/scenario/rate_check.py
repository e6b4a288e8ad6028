"""The sampled-loop check a run makes before anything compiles: can the chosen
controller and gains be stable at the control rate on this arm, and if not, what rate
or gain would be?

Each joint is taken as its linear loop (:func:`nacjax.plants.joints.joint_loops`) under
the command held over a tick (:mod:`nacjax.adaptation.sampled`): PD's
``−K₁ e − K₂ ė`` and the adaptive controller's ``−K_s s`` must keep the loop's spectral
radius below 1, and with the normalised law the largest rate it can reach, ``P / γ``,
must be one the loop carries. The two forms meet the same loop here (the network's
slopes in the measured state, which the paper's form adds, are not in it). The check is
made on an arm of one's own (``plant.model``) without a command-path drive, where the
loop is the arm's own (a drive's latency and rate limit are not modelled); the shipped
scenarios' gains are measured, not checked (the tuned Baxter scenarios run a K_s the
linear loop calls unstable on three joints, held by the command's limits).
"""

from __future__ import annotations

import numpy as np

from nacjax.adaptation import sampled
from nacjax.plants.joints import joint_loops
from nacjax.scenario.common import ConfigError

RATE_FACTORS = (2, 4, 5, 10, 20)  # faster control rates a failed check tries
# Below this damping ratio of a joint's mode an arm of one's own runs the desired form:
# the paper's form feeds the measured state through the model, and on a lightly damped
# spring at 100 Hz that alone (the exact model, the law off) loses to PD (studies/own_robots)
LIGHT_DAMPING = 0.3


def lightly_damped(plant) -> dict[str, float]:
    """``{joint: damping ratio}`` of the joints whose mode is damped below
    :data:`LIGHT_DAMPING` (without a command-path drive; empty otherwise)."""
    if plant.drive is not None:
        return {}
    loops = joint_loops(plant)
    return {
        name: j.damping_ratio
        for name, j in zip(plant.joint_names, loops, strict=True)
        if j.damping_ratio < LIGHT_DAMPING
    }


def problems(joints, dt: float, controller, law) -> list[tuple[int, str]]:
    """What cannot be stable at ``dt`` (empty: nothing): ``(joint, cause)`` pairs."""
    n = len(joints)
    out = []
    if controller.kind == "pd":
        k1, k2 = (
            np.broadcast_to(np.asarray(v, float), (n,)) for v in (controller.k1, controller.k2)
        )
        for i, j in enumerate(joints):
            r = sampled.pd_radius(j, dt, k1[i], k2[i])
            if r >= 1.0:
                top = sampled.largest_feedback_gain([j], dt, k1[i] / k2[i])[0] if k2[i] else None
                more = f"; stable below K2 = {top:.3g} at this K1/K2" if top else ""
                out.append((i, f"PD's K1, K2 = {k1[i]:g}, {k2[i]:g} (radius {r:.2f}{more})"))
        return out
    lam, ks = (np.broadcast_to(np.asarray(v, float), (n,)) for v in (controller.lam, controller.ks))
    normalised = "normalised" in law.modification_tuple() and law.gamma > 0
    for i, j in enumerate(joints):
        r = sampled.feedback_radius([j], dt, lam[i], ks[i])
        if r >= 1.0:
            top = sampled.largest_feedback_gain([j], dt, lam[i])[0]
            out.append(
                (
                    i,
                    f"K_s = {ks[i]:g} with Λ = {lam[i]:g} (radius {r:.2f}; stable below "
                    f"K_s = {top:.3g})",
                )
            )
        elif normalised and law.P / law.gamma > (
            carried := sampled.largest_rate([j], dt, lam[i], ks[i])
        ):
            out.append(
                (
                    i,
                    f"the normalised law's rate up to P / γ = {law.P / law.gamma:g} (the loop "
                    f"carries {carried:.3g})",
                )
            )
    return out


def accepted_rate(config, plant, rate: float) -> bool:
    """Whether ``run.control_hz = rate`` is a rate the scenario takes: a whole number of
    the model's timesteps per tick, and every check of the config (the buffer's and the
    metrics' rates, the blocks and the run's length in whole ticks)."""
    from nacjax.scenario.fields import with_overrides

    steps = 1.0 / (rate * plant.timestep)
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-6:
        return False
    try:
        with_overrides(config, {"run.control_hz": rate}).metric_stride()
    except ConfigError:
        return False
    return True


def faster_rates(config, plant) -> list[float]:
    """The faster control rates (``RATE_FACTORS`` × ``run.control_hz``) the scenario
    takes and, on a plant without a drive (the sampled loop's model has none), at which
    the sampled loop of every joint is stable; slowest first."""
    hz = config.run.control_hz
    rates = [hz * f for f in RATE_FACTORS if accepted_rate(config, plant, hz * f)]
    if plant.drive is not None:
        return rates
    joints = joint_loops(plant)
    return [r for r in rates if not problems(joints, 1.0 / r, config.controller, config.law)]


def check(config, plant) -> None:
    """Raise :class:`ConfigError` before compiling where the loop cannot be stable at
    ``run.control_hz``, naming the joints, the causes and the slowest faster rate the
    scenario takes at which it would be (:func:`faster_rates`)."""
    if plant.drive is not None or not config.plant.model:
        return
    joints = joint_loops(plant)
    hz = config.run.control_hz
    found = problems(joints, 1.0 / hz, config.controller, config.law)
    if not found:
        return

    faster = faster_rates(config, plant)
    where = (
        f"At {faster[0]:g} Hz it would be (--set run.control_hz={faster[0]:g})"
        if faster
        else "No faster rate the model's timestep allows makes it so: lower the gains"
    )
    raise ConfigError(
        f"{config.name}: at {hz:g} Hz the sampled loop cannot be stable on {plant.path}: "
        + "; ".join(f"{plant.joint_names[i]}: {why}" for i, why in found)
        + f". {where}. (Linear loop of each joint with the command held over a tick: "
        "nacjax.scenario.rate_check.)"
    )
