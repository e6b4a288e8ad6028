"""The trials of iterative learning control: the reference repeated from rest, the
learned command updated after each trial by one of :data:`UPDATES`.

:func:`run_trials` drives any batch of rollouts, given as a function of the learned
commands ``U`` ``(B, T, n)`` (rollouts first) that returns the trials' errors ``E`` of
the same shape; each rollout has its own gain. :mod:`nacjax.compare` runs it on the
scenario's compiled program, every gain × condition × reference one rollout.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from nacjax.ilc import laws


@dataclasses.dataclass(frozen=True)
class TrialSettings:
    """``trials`` of one reference each; ``lead`` ticks of lead in the P-type update
    (the servo's lag, 0.06-0.6 s); ``q_hz`` the Q-filter's cut-off (the comparison's
    references reach 0.25 Hz); ``eps`` the probe's scale on the reversed error."""

    trials: int = 8
    lead: int = 5
    q_hz: float = 2.0
    eps: float = 0.1


def p_type(U, E, E_probe, gains, dt, settings: TrialSettings):
    """``Q(u − L e(· + δ))`` (:func:`~nacjax.ilc.laws.p_type_update`), time first."""
    return laws.p_type_update(U, E, gains, settings.lead, settings.q_hz, dt)


def gradient(U, E, E_probe, gains, dt, settings: TrialSettings):
    """``u − γ ‖e‖² / ‖Gᵀe‖² Gᵀe`` (:func:`~nacjax.ilc.laws.normalised_gradient_step`),
    ``Gᵀe`` from the probe trial, time first."""
    return laws.normalised_gradient_step(U, E, E_probe, settings.eps, gains)


@dataclasses.dataclass(frozen=True)
class Update:
    """An ILC update law: ``step(U, E, E_probe, gains, dt, settings)`` on time-first
    arrays; ``probe``: whether it needs a probe trial of the reversed error
    (:func:`~nacjax.ilc.laws.reversed_probe`) after each trial."""

    step: Callable
    probe: bool = False


UPDATES: dict[str, Update] = {
    "p-type": Update(p_type),
    "gradient": Update(gradient, probe=True),
}


def _time_first(x):
    return None if x is None else np.swapaxes(x, 0, 1)


def update(law: str, U, E, E_probe, gains, dt: float, settings: TrialSettings) -> np.ndarray:
    """The learned commands ``U`` ``(B, T, n)`` after a trial's errors ``E`` (and the
    probe trial's, where the law has one), every rollout at once, ``gains`` ``(B, 1)``."""
    u, e, e_probe = (_time_first(x) for x in (U, E, E_probe))
    return np.swapaxes(UPDATES[law].step(u, e, e_probe, gains, dt, settings), 0, 1)


@dataclasses.dataclass(frozen=True)
class TrialResult:
    """``errors[k, b]``: trial ``k``'s Frobenius norm of rollout ``b``'s error (over
    time and joints); ``diverged[k, b]``: whether ``diverged`` said so of that trial."""

    errors: np.ndarray
    diverged: np.ndarray


def run_trials(
    rollout: Callable,
    law: str,
    gains,
    shape: tuple,
    dt: float,
    settings: TrialSettings = TrialSettings(),
    diverged: Callable | None = None,
    on_trial: Callable | None = None,
) -> TrialResult:
    """``settings.trials`` trials of ``rollout(U) -> E`` (``(B, T, n)`` each, ``shape``
    ``(B, T, n)``), from ``U = 0``; after each but the last, the update ``law``
    (:data:`UPDATES`) with the rollouts' ``gains`` ``(B,)``. ``diverged(e)`` of one
    rollout's trial error ``(T, n)`` (default: never); ``on_trial(k, errors)`` after
    each trial (progress)."""
    if law not in UPDATES:
        raise ValueError(f"ILC update {law!r}: choose from {list(UPDATES)}")
    rollout_gains = np.asarray(gains, np.float64)[:, None]  # (B, 1)
    U = np.zeros(shape)
    errors, gone = [], []
    for k in range(settings.trials):
        E = rollout(U)
        errors.append(np.sqrt(np.sum(E**2, axis=(1, 2))))
        gone.append([bool(diverged(e)) if diverged else False for e in E])
        if on_trial is not None:
            on_trial(k, errors[-1])
        if k == settings.trials - 1:
            break
        probe = None
        if UPDATES[law].probe:
            reversed_e = laws.reversed_probe(_time_first(U), _time_first(E), settings.eps)
            probe = rollout(_time_first(reversed_e))
        U = update(law, U, E, probe, rollout_gains, dt, settings)
    return TrialResult(np.asarray(errors), np.asarray(gone))
