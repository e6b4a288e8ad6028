"""Neural adaptive controller (paper eq. 6): ``θ_m = Y(θ̇_r, θ, θ̇, θ̈_r) â − K_s s − k sgn(s)``.

With ``e = θ − θ_d``, ``s = ė + Λe``, ``θ̇_r = θ̇_d − Λe`` and ``θ̈_r = θ̈_d − Λė``.
The switching term is the exact ``sgn(s)`` or, with a boundary layer of width
``φ``, ``sat(s / φ)``, which removes the chattering of the exact sign at the cost
of a residual error of order ``φ``.
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from nacjax.controllers.base import Reference, Signals, as_gain

SWITCHING = ("sign", "saturation")


@struct.dataclass
class AdaptiveGains:
    """Gains of the adaptive controller, each ``(n,)``.

    Attributes:
      lam: ``Λ`` (1/s, > 0): the sliding surface ``s = ė + Λe``.
      ks: ``K_s`` (rad·s/rad, >= 0).
      k: robust switching gain (rad, >= 0).
      phi: boundary-layer width (rad/s, > 0), used with ``switching='saturation'``.
    """

    lam: jnp.ndarray
    ks: jnp.ndarray
    k: jnp.ndarray
    phi: jnp.ndarray


def adaptive_gains(n: int, lam=1.0, ks=0.1, k=0.0, phi=0.05) -> AdaptiveGains:
    """Validated gains (scalars broadcast to every joint)."""
    return AdaptiveGains(
        lam=as_gain("Lambda", lam, n),
        ks=as_gain("Ks", ks, n, allow_zero=True),
        k=as_gain("k", k, n, allow_zero=True),
        phi=as_gain("phi", phi, n),
    )


def paper_gains() -> AdaptiveGains:
    """The paper's Baxter gains (Experiment I): ``k = 5``, ``Λ``, ``K_s`` as published."""
    return adaptive_gains(
        7, lam=[3, 6, 3, 20, 10, 10, 10], ks=[0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01], k=5.0
    )


def switching_term(gains: AdaptiveGains, s, switching: str):
    if switching == "sign":
        return gains.k * jnp.sign(s)
    if switching == "saturation":
        return gains.k * jnp.clip(s / gains.phi, -1.0, 1.0)
    raise ValueError(f"switching must be one of {SWITCHING}, got {switching!r}")


def adaptive_command(
    network,
    gains: AdaptiveGains,
    regressor_params,
    a_hat,
    q,
    qd,
    ref: Reference,
    switching: str = "sign",
):
    """``(θ_m, Signals)`` of the neural adaptive controller."""
    e, edot = q - ref.q, qd - ref.qd
    s = edot + gains.lam * e
    qd_r = ref.qd - gains.lam * e
    qdd_r = ref.qdd - gains.lam * edot
    Y = network.regressor(regressor_params, qd_r, q, qd, qdd_r)
    cmd = Y @ a_hat - gains.ks * s - switching_term(gains, s, switching)
    return cmd, Signals(e=e, edot=edot, s=s, qd_r=qd_r, qdd_r=qdd_r, Y=Y, command=cmd)
