"""PD baseline on the motor position (paper eq. 4): ``θ_m = θ_d − K₁e − K₂ė``."""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from nacjax.controllers.base import (
    Controller,
    ControllerState,
    Reference,
    Signals,
    StepInfo,
    Structure,
    as_gain,
    check_dt,
)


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
    """``(θ_m, Signals)`` of the PD baseline (plus ``ref.feedforward`` where the
    reference carries one)."""
    e, edot = q - ref.q, qd - ref.qd
    cmd = ref.q - gains.k1 * e - gains.k2 * edot
    if ref.feedforward is not None:
        cmd = cmd + ref.feedforward
    n = q.shape[0]
    return cmd, Signals(
        e=e, edot=edot, s=edot + e, qd_r=ref.qd, qdd_r=ref.qdd, Y=jnp.zeros((n, 0)), command=cmd
    )


def pd(dt: float = 0.01) -> Controller:
    """The PD baseline as a :class:`Controller` (``â`` is carried, never adapted)."""
    check_dt(dt)

    def init(a0, q0):
        return ControllerState(
            a_hat=jnp.asarray(a0, jnp.float32),
            adapt_state=(),
            last_command=jnp.asarray(q0, jnp.float32),
        )

    def step(gains, regressor_params, state, q, qd, ref, adapt_active=True):
        del regressor_params, adapt_active
        cmd, signals = pd_command(gains.pd, q, qd, ref)
        info = StepInfo.unguarded(signals, jnp.zeros_like(state.a_hat))
        return cmd, state._replace(last_command=cmd), info

    return Controller(init=init, step=step, dt=dt, structure=Structure("pd"))
