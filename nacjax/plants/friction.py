"""Joint friction models as pure functions of joint velocity.

One parametric family covers both models of the paper's pendulum study:

    tau_f(v) = -( b v + (F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / v_eps) )

* viscous + Coulomb: ``F_s = F_c`` (the exponential term vanishes);
* Stribeck: ``F_s > F_c`` breakaway torque decaying to ``F_c`` with speed ``v_s``.

``tanh(v / v_eps)`` is a smooth sign, so the torque is differentiable and the
plant can be stepped by an explicit integrator; ``v_eps`` (rad/s) sets the width of
the transition through zero velocity. Friction is integrated explicitly, so its
slope must stay inside the step's stable range: ``dt · F_s / (v_eps · I) < 2`` for
the lightest link inertia ``I`` (Baxter's wrist, ~0.01 kg·m² effective, with
``dt = 1 ms`` and ``F_s = 0.6 N·m`` needs ``v_eps > 0.03 rad/s``; default 0.05). Friction is applied to MJX through
``qfrc_applied`` (a frictionloss that is zero at ``put_model`` time creates no
constraint rows, so MJX's own friction cannot be switched on inside a rollout).

Every field is an array of shape ``(n,)`` (one entry per joint), so a batch of
friction parameter sets is a ``FrictionParams`` whose leaves carry a batch axis.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class FrictionParams:
    """Per-joint friction parameters, all of shape ``(n,)``, SI units.

    Attributes:
      viscous: ``b``, N·m·s/rad.
      coulomb: ``F_c``, N·m, the sliding (Coulomb) level.
      static: ``F_s``, N·m, the breakaway level (``= coulomb`` for no Stribeck effect).
      stribeck_velocity: ``v_s``, rad/s, decay speed of the Stribeck term (> 0).
      smoothing_velocity: ``v_eps``, rad/s, width of the smooth sign (> 0).
    """

    viscous: jnp.ndarray
    coulomb: jnp.ndarray
    static: jnp.ndarray
    stribeck_velocity: jnp.ndarray
    smoothing_velocity: jnp.ndarray


def _per_joint(name: str, value, n: int, positive: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float32)
    if arr.ndim == 0:
        arr = np.full((n,), arr, dtype=np.float32)
    if arr.shape != (n,):
        raise ValueError(f"friction {name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"friction {name} must be finite, got {arr}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"friction {name} must be > 0, got {arr}")
    if not positive and np.any(arr < 0):
        raise ValueError(f"friction {name} must be >= 0, got {arr}")
    return arr


def stribeck(
    n: int, viscous=0.0, coulomb=0.0, static=None, stribeck_velocity=0.1, smoothing_velocity=0.05
) -> FrictionParams:
    """Stribeck friction for ``n`` joints (scalars broadcast to every joint).

    Args:
      n: number of joints.
      viscous: ``b`` in N·m·s/rad (>= 0).
      coulomb: ``F_c`` in N·m (>= 0).
      static: ``F_s`` in N·m (>= ``coulomb``); ``None`` means ``coulomb``.
      stribeck_velocity: ``v_s`` in rad/s (> 0).
      smoothing_velocity: ``v_eps`` in rad/s (> 0).

    Returns:
      A :class:`FrictionParams` with leaves of shape ``(n,)``.
    """
    b = _per_joint("viscous", viscous, n)
    fc = _per_joint("coulomb", coulomb, n)
    fs = fc if static is None else _per_joint("static", static, n)
    if np.any(fs < fc):
        raise ValueError(f"friction static ({fs}) must be >= coulomb ({fc})")
    vs = _per_joint("stribeck_velocity", stribeck_velocity, n, positive=True)
    ve = _per_joint("smoothing_velocity", smoothing_velocity, n, positive=True)
    return FrictionParams(b, fc, fs, vs, ve)


def viscous_coulomb(n: int, viscous=0.0, coulomb=0.0, smoothing_velocity=0.05) -> FrictionParams:
    """Viscous plus (smoothed) Coulomb friction: :func:`stribeck` with ``F_s = F_c``."""
    return stribeck(n, viscous, coulomb, None, 1.0, smoothing_velocity)


def no_friction(n: int) -> FrictionParams:
    """Zero friction on ``n`` joints."""
    return viscous_coulomb(n)


def friction_torque(params: FrictionParams, qvel: jnp.ndarray) -> jnp.ndarray:
    """Friction torque (N·m, opposing motion) at joint velocities ``qvel`` (rad/s)."""
    level = params.coulomb + (params.static - params.coulomb) * jnp.exp(
        -jnp.square(qvel / params.stribeck_velocity)
    )
    return -(params.viscous * qvel + level * jnp.tanh(qvel / params.smoothing_velocity))


def select(switched, before: FrictionParams, after: FrictionParams) -> FrictionParams:
    """``after`` where ``switched`` is true, else ``before`` (traced, no branching)."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(switched, b, a), before, after)
