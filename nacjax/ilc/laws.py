"""Iterative learning control: a feedforward learned over repetitions of one reference.

The reference repeats; after each trial the learned command ``u`` (added to the PD
baseline's, :class:`Learned`) is updated from the trial's tracking error
``e = θ − θ_d`` ``(T, n)``:

- **P-type with a Q-filter** (Arimoto et al. 1984; Bristow, Tharayil & Alleyne 2006):
  ``u ← Q(u − L e(· + δ))``, ``δ`` ticks of lead for the loop's delay, ``Q`` a zero-phase
  low-pass (:func:`zero_phase_lowpass`) that keeps the learning where the loop can
  follow.
- **Gradient ILC by time reversal** (model-free, Ye & Wang 2005 in its adjoint form):
  ``u ← u − α Gᵀ e``, the trial's linearised map ``G`` transposed by time reversal: for a
  causal time-invariant ``G``, ``Gᵀ = J G J`` (``J`` reverses time), so one extra trial
  with the input ``u + ε J e`` gives ``Gᵀ e ≈ J (y' − y) / ε``
  (:func:`gradient_step`).

Each is a pure function of arrays with time on the first axis (``(T, n)``, or ``(T, B,
n)`` for a batch of rollouts, their gains ``(B, 1)``); :mod:`nacjax.ilc.trials` runs the
trials, :mod:`nacjax.compare` the ILC methods beside the comparison's other methods.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct
from scipy import signal

from nacjax.controllers.base import Reference


@struct.dataclass
class Learned:
    """A reference with a learned command: ``base(t)`` with ``feedforward = u[k]`` at
    the tick ``k = round(t / dt)`` (held past the end)."""

    base: object
    u: jnp.ndarray  # (T, n)
    dt: float = struct.field(pytree_node=False)

    def __call__(self, t) -> Reference:
        k = jnp.clip(jnp.round(t / self.dt).astype(jnp.int32), 0, self.u.shape[0] - 1)
        return self.base(t).replace(feedforward=self.u[k])


def zero_phase_lowpass(x, cutoff_hz: float, dt: float) -> np.ndarray:
    """``x`` ``(T, ...)`` through a first-order low-pass along time forward, then backward
    (no phase lag; the gain of a second-order filter, ``1 / (1 + (f / f_c)²)``), each
    pass starting at rest at its first sample. ``inf``: ``x``."""
    x = np.asarray(x, np.float64)
    if not np.isfinite(cutoff_hz):
        return x
    a = -np.expm1(-2.0 * np.pi * cutoff_hz * dt)
    b, den = [a], [1.0, a - 1.0]  # y[k] = a x[k] + (1 − a) y[k−1]

    def once(z):  # from y[−1] = z[0]: the state (1 − a) z[0]
        return signal.lfilter(b, den, z, axis=0, zi=(1.0 - a) * z[:1])[0]

    return once(once(x)[::-1])[::-1]


def p_type_update(u, e, gain, lead: int, cutoff_hz: float, dt: float) -> np.ndarray:
    """``Q(u − L e(· + δ))``: ``gain`` ``L`` (scalar or ``(n,)``), ``lead`` ``δ`` ticks
    (the error's last value held), ``cutoff_hz`` the Q-filter's."""
    e = np.asarray(e, np.float64)
    if lead:
        e = np.concatenate([e[lead:], np.repeat(e[-1:], lead, axis=0)])
    return zero_phase_lowpass(np.asarray(u, np.float64) - np.asarray(gain) * e, cutoff_hz, dt)


def reversed_probe(u, e, eps: float) -> np.ndarray:
    """The input of the extra trial: ``u + ε J e`` (``J``: time reversed)."""
    return np.asarray(u, np.float64) + eps * np.asarray(e, np.float64)[::-1]


def adjoint(y, y_probe, eps: float) -> np.ndarray:
    """``Gᵀ e = J (y_probe − y) / ε`` from the probe trial's output ``y_probe`` and the
    trial's ``y`` (the error, or the position: the difference is the same)."""
    return (np.asarray(y_probe, np.float64) - np.asarray(y, np.float64))[::-1] / eps


def gradient_step(u, y, y_probe, eps: float, step) -> np.ndarray:
    """``u − α Gᵀ e`` (:func:`adjoint`), ``step`` ``α``."""
    return np.asarray(u, np.float64) - np.asarray(step) * adjoint(y, y_probe, eps)


def normalised_gradient_step(u, e, e_probe, eps: float, gain) -> np.ndarray:
    """``u − γ ‖e‖² / ‖Gᵀe‖² Gᵀe``: the gradient step scaled per rollout by its own
    error, the norms over time and joints (``gain`` ``γ``)."""
    e = np.asarray(e, np.float64)
    gte = adjoint(e, e_probe, eps)
    axes = (0, e.ndim - 1)
    scale = np.sum(e * e, axis=axes, keepdims=True) / np.maximum(
        np.sum(gte * gte, axis=axes, keepdims=True), 1e-30
    )
    return np.asarray(u, np.float64) - np.asarray(gain) * scale * gte
