"""Signals shared by the controllers: reference, tracking errors, command limits."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class Reference:
    """Desired joint trajectory at one instant: ``q``, ``qd``, ``qdd``, each ``(n,)``."""

    q: jnp.ndarray
    qd: jnp.ndarray
    qdd: jnp.ndarray


@struct.dataclass
class Signals:
    """What one control step computed, for the adaptation law and the log.

    Attributes:
      e: ``θ − θ_d``; edot: ``θ̇ − θ̇_d``; s: ``ė + Λe`` (PD: ``s = ė + e``, unused).
      qd_r, qdd_r: ``θ̇_r = θ̇_d − Λe``, ``θ̈_r = θ̈_d − Λė``.
      Y: the regressor ``(n, N)`` at ``(θ̇_r, θ, θ̇, θ̈_r)`` (PD: zeros ``(n, 0)``).
      command: the command before saturation, ``(n,)``.
    """

    e: jnp.ndarray
    edot: jnp.ndarray
    s: jnp.ndarray
    qd_r: jnp.ndarray
    qdd_r: jnp.ndarray
    Y: jnp.ndarray
    command: jnp.ndarray


def as_gain(
    name: str, value, n: int, *, positive: bool = True, allow_zero: bool = False
) -> jnp.ndarray:
    """A per-joint gain: scalar or ``(n,)``, validated when concrete, passed through when traced."""
    try:
        arr = np.asarray(value, dtype=np.float32)
    except Exception:  # a tracer: validated where it was made
        arr = None
    if arr is None:
        value = jnp.asarray(value, jnp.float32)
        return jnp.broadcast_to(value, (n,)) if value.ndim == 0 else value
    if arr.ndim == 0:
        arr = np.full((n,), arr, dtype=np.float32)
    if arr.shape != (n,):
        raise ValueError(
            f"gain {name} must be a scalar or have shape ({n},), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"gain {name} must be finite, got {arr}")
    if positive:
        bad = arr < 0 if allow_zero else arr <= 0
        if np.any(bad):
            rel = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"gain {name} must be {rel} on every joint, got {arr}")
    return jnp.asarray(arr)
