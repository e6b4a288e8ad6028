"""Desired trajectories: sums of sinusoids (analytic derivatives) and Schroeder multisines."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.controllers.base import Reference


@struct.dataclass
class Sinusoids:
    """``θ_d,i(t) = offset_i + Σ_k amplitude_ik sin(2π frequency_ik t + phase_ik)``.

    ``amplitude``, ``frequency`` (Hz), ``phase`` (rad): ``(n, K)``; ``offset``: ``(n,)``.
    Derivatives are analytic, so ``θ̇_d`` and ``θ̈_d`` are exact.
    """

    amplitude: jnp.ndarray
    frequency: jnp.ndarray
    phase: jnp.ndarray
    offset: jnp.ndarray

    def __call__(self, t) -> Reference:
        w = 2 * jnp.pi * self.frequency
        arg = w * t + self.phase
        q = self.offset + jnp.sum(self.amplitude * jnp.sin(arg), axis=-1)
        qd = jnp.sum(self.amplitude * w * jnp.cos(arg), axis=-1)
        qdd = -jnp.sum(self.amplitude * w * w * jnp.sin(arg), axis=-1)
        return Reference(q=q, qd=qd, qdd=qdd)


def at_times(reference, t) -> Reference:
    """``reference`` at each time of ``t`` ``(T,)``: a :class:`Reference` of ``(T, n)``
    arrays, traceable. One time after another (``lax.map``), never ``vmap`` over ``t``:
    XLA:CPU (jaxlib 0.10.2) compiles ``jit(vmap)`` of a multi-harmonic reference over
    more than a few thousand times wrongly (``docs/traps.md``,
    ``tests/test_references.py``)."""
    return jax.lax.map(reference, jnp.asarray(t, jnp.float32))


def sinusoids(amplitude, frequency, phase=None, offset=None) -> Sinusoids:
    """Validated :class:`Sinusoids`; 1-D inputs mean one harmonic per joint."""
    amp = np.atleast_1d(np.asarray(amplitude, np.float32))
    freq = np.atleast_1d(np.asarray(frequency, np.float32))
    if amp.ndim == 1:
        amp = amp[:, None]
    if freq.ndim == 1:
        freq = freq[:, None]
    amp, freq = np.broadcast_arrays(amp, freq)
    n = amp.shape[0]
    ph = (
        np.zeros_like(amp)
        if phase is None
        else np.broadcast_to(np.asarray(phase, np.float32).reshape(n, -1), amp.shape)
    )
    off = (
        np.zeros(n, np.float32)
        if offset is None
        else np.broadcast_to(np.asarray(offset, np.float32), (n,))
    )
    return _checked(amp, freq, ph, off)


def _checked(amp, freq, phase, offset) -> Sinusoids:
    """:class:`Sinusoids` of float32 arrays (any leading axes), refused where a field is
    not finite or a frequency is negative."""
    for name, x in (("amplitude", amp), ("frequency", freq), ("phase", phase), ("offset", offset)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"reference {name} must be finite")
    if np.any(freq < 0):
        raise ValueError("reference frequency must be >= 0")
    f = np.float32
    return Sinusoids(amp.astype(f), freq.astype(f), phase.astype(f), offset.astype(f))


def random_sinusoids(
    key_seed: int, joint_range, n_harmonics: int = 2, freq_range=(0.05, 0.4), fill: float = 0.5
) -> Sinusoids:
    """Random multi-joint sinusoids inside ``joint_range`` ``(n, 2)``.

    Each joint is centred in its range and its amplitudes sum to ``fill`` times
    the half-range, so the trajectory stays inside the limits.
    """
    batch = random_sinusoids_batch([key_seed], joint_range, n_harmonics, freq_range, fill)
    return jax.tree_util.tree_map(lambda x: x[0], batch)


def random_sinusoids_batch(
    seeds, joint_range, n_harmonics: int = 2, freq_range=(0.05, 0.4), fill: float = 0.5
) -> Sinusoids:
    """:func:`random_sinusoids` of every seed of ``seeds``, stacked on a leading axis.

    Each seed's numbers come from its own generator (``np.random.default_rng(seed)``,
    weights, frequencies and phases in that order, as uniform draws make them); the
    rest is one vectorised computation for the batch.
    """
    jr = np.asarray(joint_range, np.float64)
    n, k = jr.shape[0], n_harmonics
    u = np.stack([np.random.default_rng(s).random((3, n, k)) for s in seeds])
    bounded = np.isfinite(jr).all(1)  # a continuous joint: ±π/2 about 0
    safe = np.where(bounded[:, None], jr, 0.0)
    half = np.where(bounded, (safe[:, 1] - safe[:, 0]) / 2, np.pi / 2)
    centre = np.where(bounded, safe.mean(1), 0.0)
    lo, hi = (float(f) for f in freq_range)
    # Generator.uniform(low, high) is low + (high - low) * random(): the same numbers
    w = 0.5 + 0.5 * u[:, 0]
    amp = fill * half[:, None] * w / w.sum(-1, keepdims=True)
    freq = lo + (hi - lo) * u[:, 1]
    phase = 2 * np.pi * u[:, 2]
    return _checked(amp, freq, phase, np.broadcast_to(centre, (len(u), n)))


def initial_position(reference) -> np.ndarray:
    """``θ_d(0)`` on the host: a :class:`Sinusoids` (any leading axes) in NumPy float32,
    without a device call; any other reference evaluated at ``t = 0``."""
    if isinstance(reference, Sinusoids):
        amp, phase, offset = (
            np.asarray(x) for x in (reference.amplitude, reference.phase, reference.offset)
        )
        return offset + np.sum(amp * np.sin(phase), axis=-1)
    return np.asarray(reference(0.0).q)


def schroeder_multisine(
    n_samples: int, dt: float, amplitude: float, f_min: float, f_max: float, n_freqs: int = 20
) -> np.ndarray:
    """A Schroeder-phase multisine of ``n_samples`` at step ``dt`` (low crest factor).

    Phases ``φ_k = −π k (k − 1) / K`` (Schroeder, 1970); the signal is scaled so
    that its peak is ``amplitude``.
    """
    if n_samples < 2 or dt <= 0 or not (0 < f_min < f_max):
        raise ValueError("schroeder_multisine needs n_samples >= 2, dt > 0, 0 < f_min < f_max")
    t = np.arange(n_samples) * dt
    f = np.linspace(f_min, f_max, n_freqs)
    k = np.arange(1, n_freqs + 1)
    phase = -np.pi * k * (k - 1) / n_freqs
    x = np.sum(np.sin(2 * np.pi * f[:, None] * t[None] + phase[:, None]), axis=0)
    return amplitude * x / np.abs(x).max()
