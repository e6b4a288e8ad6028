"""What the paper's protocols share in measuring: the references a protocol runs on, a
timed batch of rollouts, and the numbers read off a batch's logs (slow updates,
saturated ticks, servo torque at its limit)."""

from __future__ import annotations

import time

import jax
import numpy as np

from nacjax import progress
from nacjax.scenario.common import index_tree
from nacjax.scenario.fields import with_overrides
from nacjax.scenario.program import run_configs


def seed_configs(config) -> list:
    """``config`` and the same protocol on each of its ``reference.more_seeds``."""
    more = config.reference.other_seeds()
    return [config] + [with_overrides(config, {"reference.seed": s}) for s in more]


def timed_run(configs, label: str):
    """``(plant, carry, logs, updates, wall)`` of ``configs`` run as one batch (the
    learning programs report the simulated time as they go: :func:`nacjax.progress.live`)."""
    t0 = time.perf_counter()
    progress.say(f"{label}: compiling and running {len(configs)} rollout(s) …")
    with progress.live():
        plant, carry, logs, updates = run_configs(configs)
    jax.block_until_ready(logs)
    progress.say(f"{label}: done in {time.perf_counter() - t0:.1f} s")
    return plant, carry, logs, updates, time.perf_counter() - t0


def update_rows(updates, i: int, control_hz: float) -> list[dict]:
    """Rollout ``i``'s slow updates that ran: start, buffer error before and after,
    accepted, samples, slope change (none without a slow loop)."""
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
