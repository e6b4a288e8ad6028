"""Per-rollout plant variations: payload, friction, stiffness, sensor noise, and a
reality gap in the arm's inertial parameters.

A :class:`Variation` is traced data: every leaf can carry a leading batch axis, so
one compiled program runs many variants under ``jax.vmap``. Events (payload
attachment, friction switch) are times in the variation, evaluated inside the
jitted loop, never Python branches. The MJX model itself stays shared: the step
writes the varied fields (``body_mass``, ``body_inertia``, actuator gains) into it
at every control tick, which is what the ``in_axes`` idiom of batching model
fields would do, but also lets a field change at an event time.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.plants.drive import Drive
from nacjax.plants.friction import FrictionParams, no_friction
from nacjax.plants.inertial import BodyGap
from nacjax.plants.model import Plant


@struct.dataclass
class Variation:
    """Variations of one rollout (add a leading axis to every leaf for a batch).

    Attributes:
      payload_mass: payload at the end effector from ``payload_time`` on, kg (>= 0);
        a scalar, or ``(K,)`` for a schedule: mass ``k`` from ``payload_time[k]`` on.
      payload_time: time the payload attaches, s (``(K,)``, increasing, for a schedule).
      friction_before: friction until ``friction_switch_time``.
      friction_after: friction from ``friction_switch_time`` on.
      friction_switch_time: s.
      stiffness_scale: ``(n,)`` factor on each spring stiffness (> 0).
      noise_std_q: standard deviation of the position measurement noise, rad.
      noise_std_qd: standard deviation of the velocity measurement noise, rad/s.
      drive: the command path between ``θ_m`` and the spring (:mod:`nacjax.plants.drive`;
        ``None``: none, eq. 1).
      gap: factors on every body's mass, centre of mass and inertia
        (:class:`~nacjax.plants.inertial.BodyGap`, the reality gap; ``None``: the model's
        own, and a program without the gap's stages). The drive's gravity feedforward
        keeps the nominal arm.
    """

    payload_mass: jnp.ndarray
    payload_time: jnp.ndarray
    friction_before: FrictionParams
    friction_after: FrictionParams
    friction_switch_time: jnp.ndarray
    stiffness_scale: jnp.ndarray
    noise_std_q: jnp.ndarray
    noise_std_qd: jnp.ndarray
    drive: Drive | None
    gap: BodyGap | None = None


def _scalar(name: str, value, minimum: float = -math.inf, strict: bool = False) -> jnp.ndarray:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    bad = (v <= minimum) if strict else (v < minimum)
    if math.isnan(v) or bad:
        rel = ">" if strict else ">="
        raise ValueError(f"{name} must be {rel} {minimum}, got {v}")
    return np.float32(v)


def _payload(mass, time) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Validated payload mass and time: two scalars, or a schedule of two ``(K,)``."""
    if np.ndim(mass) == 0 and np.ndim(time) == 0:
        return _scalar("payload_mass", mass, 0.0), _scalar("payload_time", time)
    try:
        m = np.asarray(mass, dtype=np.float64).reshape(-1)
        t = np.asarray(time, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError("payload_mass and payload_time must be numbers or sequences") from None
    if m.size == 0 or m.shape != t.shape:
        raise ValueError(
            f"a payload schedule needs payload_mass and payload_time of the same length >= 1, "
            f"got {m.size} and {t.size}"
        )
    if np.isnan(m).any() or (m < 0).any():
        raise ValueError(f"payload_mass must be >= 0, got {m.tolist()}")
    if np.isnan(t).any() or (np.diff(t) <= 0).any():
        raise ValueError(f"payload_time must be strictly increasing, got {t.tolist()}")
    return m.astype(np.float32), t.astype(np.float32)


def payload_at(variation: Variation, t) -> jnp.ndarray:
    """The payload mass in effect at time ``t`` (one rollout's variation)."""
    times = jnp.atleast_1d(variation.payload_time)
    masses = jnp.atleast_1d(variation.payload_mass)
    last = jnp.sum(t >= times) - 1  # the latest event at or before t; -1: none yet
    return jnp.where(last >= 0, masses[jnp.maximum(last, 0)], 0.0)


def nominal(
    plant: Plant,
    payload_mass=0.0,
    payload_time=0.0,
    friction_before: FrictionParams | None = None,
    friction_after: FrictionParams | None = None,
    friction_switch_time: float = math.inf,
    stiffness_scale=1.0,
    noise_std_q: float = 0.0,
    noise_std_qd: float = 0.0,
    drive: Drive | None = None,
    gap: BodyGap | None = None,
) -> Variation:
    """One validated :class:`Variation` (defaults: the model as loaded, no noise).

    Args:
      plant: the plant the variation applies to.
      payload_mass: kg, >= 0; needs a payload body in the model when > 0. A sequence
        gives a schedule (the payload changes at each of ``payload_time``; none before
        the first).
      payload_time: s, when the payload attaches (``inf``: never); a sequence of
        increasing times, as long as ``payload_mass``, for a schedule.
      friction_before: friction before the switch (default: none).
      friction_after: friction after the switch (default: same as before).
      friction_switch_time: s (``inf``: never).
      stiffness_scale: scalar or ``(n,)``, > 0.
      noise_std_q: rad, >= 0.
      noise_std_qd: rad/s, >= 0.
      drive: the command path (default: the plant's, ``plant.drive``).
      gap: the reality gap (:func:`~nacjax.plants.inertial.draw_gap`; default none).
    """
    n = plant.n_joints
    mass, when = _payload(payload_mass, payload_time)
    if float(np.max(mass)) > 0 and plant.payload_body < 0:
        raise ValueError(f"payload_mass > 0 but {plant.path} has no payload body")
    scale = np.asarray(stiffness_scale, dtype=np.float32)
    if scale.ndim == 0:
        scale = np.full((n,), scale, dtype=np.float32)
    if scale.shape != (n,):
        raise ValueError(
            f"stiffness_scale must be a scalar or have shape ({n},), got {scale.shape}"
        )
    if not np.all(scale > 0) or not np.all(np.isfinite(scale)):
        raise ValueError(f"stiffness_scale must be finite and > 0, got {scale}")
    before = no_friction(n) if friction_before is None else friction_before
    after = before if friction_after is None else friction_after
    for label, f in (("friction_before", before), ("friction_after", after)):
        if not isinstance(f, FrictionParams):
            raise ValueError(f"{label} must be FrictionParams, got {type(f).__name__}")
        if any(np.shape(x) != (n,) for x in jax.tree_util.tree_leaves(f)):
            raise ValueError(f"{label} must have leaves of shape ({n},)")
    return Variation(
        payload_mass=mass,
        payload_time=when,
        friction_before=before,
        friction_after=after,
        friction_switch_time=_scalar("friction_switch_time", friction_switch_time),
        stiffness_scale=np.asarray(scale, np.float32),
        noise_std_q=_scalar("noise_std_q", noise_std_q, 0.0),
        noise_std_qd=_scalar("noise_std_qd", noise_std_qd, 0.0),
        drive=plant.drive if drive is None else _check_drive(drive, n, plant.n_substeps),
        gap=_check_gap(gap, plant),
    )


def _check_gap(gap: BodyGap | None, plant: Plant) -> BodyGap | None:
    if gap is None:
        return None
    if not isinstance(gap, BodyGap):
        raise ValueError(
            f"gap must be a BodyGap (nacjax.plants.inertial), got {type(gap).__name__}"
        )
    nb = int(np.shape(plant.model.body_mass)[0])
    shapes = (np.shape(gap.mass), np.shape(gap.com), np.shape(gap.inertia))
    if shapes != ((nb,), (nb, 3), (nb,)):
        raise ValueError(f"gap must have shapes ({nb},), ({nb}, 3), ({nb},); got {shapes}")
    if not all(np.all(np.asarray(x) > 0) for x in (gap.mass, gap.inertia)):
        raise ValueError("gap factors on mass and inertia must be > 0")
    return gap


def _check_drive(d: Drive, n: int, n_substeps: int) -> Drive:
    if d is None:
        return None
    if not isinstance(d, Drive):
        raise ValueError(f"drive must be a Drive (nacjax.plants.drive), got {type(d).__name__}")
    lat = np.asarray(d.latency_steps)
    if lat.ndim == 0 and not (0 <= int(lat) <= n_substeps):
        raise ValueError(
            f"drive latency_steps must be in 0..{n_substeps} (one control tick), got {int(lat)}"
        )
    return d


def stack(variations: list[Variation]) -> Variation:
    """Stack variations into one batched :class:`Variation` (leading axis)."""
    if not variations:
        raise ValueError("stack needs at least one variation")
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *variations)


def batch_size(variation: Variation) -> int | None:
    """Leading batch size of a variation, ``None`` if it is a single one."""
    nd = jnp.ndim(variation.friction_switch_time)  # a scalar per rollout
    return None if nd == 0 else int(variation.friction_switch_time.shape[0])


def randomize(
    plant: Plant,
    key: jax.Array,
    batch: int,
    base: Variation | None = None,
    payload_mass_range: tuple[float, float] = (0.0, 1.5),
    viscous_range: tuple[float, float] = (0.0, 0.5),
    coulomb_range: tuple[float, float] = (0.0, 0.3),
    stiffness_scale_range: tuple[float, float] = (0.9, 1.1),
) -> tuple[Variation, Variation]:
    """A batch of random variations around ``base``, with its ``vmap`` in_axes.

    Returns:
      ``(batched, in_axes)``: ``batched`` has a leading axis of size ``batch`` on
      every leaf, ``in_axes`` is the matching pytree of ``0`` for ``jax.vmap``.
    """
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    base = nominal(plant) if base is None else base
    n = plant.n_joints
    k_mass, k_visc, k_coul, k_stiff = jax.random.split(key, 4)
    tile = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch, *jnp.shape(x))), base)
    # payload mass: U(payload_mass_range) kg (all zero where the model has no payload body)
    mass = jax.random.uniform(
        k_mass,
        (batch, *jnp.shape(base.payload_mass)),
        minval=payload_mass_range[0],
        maxval=payload_mass_range[1],
    )
    if plant.payload_body < 0:
        mass = jnp.zeros_like(mass)
    # friction after the switch: viscous U(viscous_range) N·m·s/rad, Coulomb U(coulomb_range) N·m
    visc = jax.random.uniform(k_visc, (batch, n), minval=viscous_range[0], maxval=viscous_range[1])
    coul = jax.random.uniform(k_coul, (batch, n), minval=coulomb_range[0], maxval=coulomb_range[1])
    after = tile.friction_after.replace(
        viscous=visc, coulomb=coul, static=jnp.maximum(coul, tile.friction_after.static)
    )
    # spring stiffness scale: U(stiffness_scale_range) per joint
    scale = jax.random.uniform(
        k_stiff, (batch, n), minval=stiffness_scale_range[0], maxval=stiffness_scale_range[1]
    )
    batched = tile.replace(payload_mass=mass, friction_after=after, stiffness_scale=scale)
    in_axes = jax.tree_util.tree_map(lambda _: 0, batched)
    return batched, in_axes
