"""Excitation signals for training data: motor-position commands ``θ_m``.

* Arms: ``n_traj`` multi-joint sinusoids, each joint a sum of two sines of
  random magnitudes and frequencies, centred in its joint range and scaled so
  that the command stays inside the range (minus a margin), as the paper's 30
  trajectories of 2500 set-points at 100 Hz.
* Pendulum: a Schroeder-phase multisine (low crest factor), 6000 samples.

All reproducible from a seed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nacjax.references import schroeder_multisine


@dataclasses.dataclass(frozen=True)
class SinusoidExcitation:
    """Random sinusoidal commands for an arm.

    Attributes:
      n_traj: number of trajectories (30).
      n_samples: set-points per trajectory (2500 = 25 s at 100 Hz).
      freq_range: Hz, range of each sine's frequency.
      fill_range: fraction of the half joint range used by a trajectory's sum of
        amplitudes (random per trajectory and joint): different magnitudes.
      centre_spread: fraction of the half range by which the centre is moved at
        random, to cover the workspace.
      margin: rad kept from each joint limit.
      seed: PRNG seed.
    """

    n_traj: int = 30
    n_samples: int = 2500
    freq_range: tuple[float, float] = (0.05, 0.5)
    fill_range: tuple[float, float] = (0.15, 0.6)
    centre_spread: float = 0.3
    margin: float = 0.1
    seed: int = 0

    def __post_init__(self):
        if self.n_traj < 1 or self.n_samples < 4:
            raise ValueError("SinusoidExcitation needs n_traj >= 1 and n_samples >= 4")
        if not (0 < self.freq_range[0] <= self.freq_range[1]):
            raise ValueError(f"freq_range must satisfy 0 < low <= high, got {self.freq_range}")
        if not (0 < self.fill_range[0] <= self.fill_range[1] <= 1):
            raise ValueError(f"fill_range must lie in (0, 1], got {self.fill_range}")
        if not (0 <= self.centre_spread and self.centre_spread + self.fill_range[1] <= 1):
            raise ValueError("centre_spread + fill_range[1] must be <= 1 to stay inside the limits")


def _finite_range(joint_range, margin):
    jr = np.asarray(joint_range, dtype=np.float64).copy()
    jr[~np.isfinite(jr[:, 0]), 0] = -np.pi
    jr[~np.isfinite(jr[:, 1]), 1] = np.pi
    lo, hi = jr[:, 0] + margin, jr[:, 1] - margin
    if np.any(lo >= hi):
        raise ValueError(f"joint range {jr.tolist()} is narrower than twice the margin {margin}")
    return lo, hi


def sinusoid_commands(
    joint_range, dt: float, cfg: SinusoidExcitation = SinusoidExcitation()
) -> np.ndarray:
    """Commands ``(n_traj, n_samples, n)`` inside ``joint_range`` ``(n, 2)``."""
    lo, hi = _finite_range(joint_range, cfg.margin)
    n = lo.shape[0]
    rng = np.random.default_rng(cfg.seed)
    half, mid = (hi - lo) / 2, (hi + lo) / 2
    t = np.arange(cfg.n_samples) * dt
    fill = rng.uniform(*cfg.fill_range, (cfg.n_traj, n))
    centre = mid + half * rng.uniform(-cfg.centre_spread, cfg.centre_spread, (cfg.n_traj, n))
    w = rng.uniform(0.3, 1.0, (cfg.n_traj, n, 2))
    amp = (fill * half)[..., None] * w / w.sum(-1, keepdims=True)
    freq = rng.uniform(*cfg.freq_range, (cfg.n_traj, n, 2))
    phase = rng.uniform(0, 2 * np.pi, (cfg.n_traj, n, 2))
    # start each sine at its phase so the command starts smoothly from its t = 0 value
    s = np.sum(
        amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None, :, None, None] + phase[:, None]),
        -1,
    )
    return (centre[:, None, :] + s).astype(np.float32)


@dataclasses.dataclass(frozen=True)
class MultisineExcitation:
    """Schroeder-phase multisine for a one-joint plant (6000 samples, as the paper)."""

    n_samples: int = 6000
    amplitude: float = 1.2
    f_min: float = 0.05
    f_max: float = 1.5
    n_freqs: int = 30
    seed: int = 0  # the signal is deterministic; kept for a uniform interface


def multisine_commands(dt: float, cfg: MultisineExcitation = MultisineExcitation()) -> np.ndarray:
    """Commands ``(1, n_samples, 1)``."""
    x = schroeder_multisine(cfg.n_samples, dt, cfg.amplitude, cfg.f_min, cfg.f_max, cfg.n_freqs)
    return x.astype(np.float32)[None, :, None]
