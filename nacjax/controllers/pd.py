"""PD baseline on the motor position (paper eq. 4): ``θ_m = θ_d − K₁e − K₂ė``."""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from nacjax.controllers.base import Reference, Signals, as_gain


@struct.dataclass
class PDGains:
    """``k1`` (rad/rad) and ``k2`` (rad·s/rad), each ``(n,)``, >= 0."""

    k1: jnp.ndarray
    k2: jnp.ndarray


def pd_gains(n: int, k1=0.2, k2=0.1) -> PDGains:
    """Validated PD gains (defaults: the paper's ``(K₁, K₂) = (0.2, 0.1)``)."""
    return PDGains(
        k1=as_gain("K1", k1, n, allow_zero=True), k2=as_gain("K2", k2, n, allow_zero=True)
    )


def pd_command(gains: PDGains, q, qd, ref: Reference):
    """``(θ_m, Signals)`` of the PD baseline."""
    e, edot = q - ref.q, qd - ref.qd
    cmd = ref.q - gains.k1 * e - gains.k2 * edot
    n = q.shape[0]
    return cmd, Signals(
        e=e, edot=edot, s=edot + e, qd_r=ref.qd, qdd_r=ref.qdd, Y=jnp.zeros((n, 0)), command=cmd
    )
