"""The arm's inertial parameters: linear in the dynamics, varied by a reality gap.

Each body's mass, first moment and inertia about its frame's origin, in its own frame,

    π_b = [m, m c_x, m c_y, m c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]   (10 per body),

enter the rigid-body dynamics linearly: ``M(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ) = Y(θ, θ̇, θ̈) π``
(Atkeson, An & Hollerbach 1986). :func:`rigid_body_torque` computes that torque for
any ``π`` by MJX's recursive Newton-Euler pass with MJX's composite-frame inertias
(``cinert``) replaced by those of ``π`` (:func:`cinert`), so its Jacobian in ``π`` is
``Y`` exactly; :mod:`nacjax.networks.rigid_body` builds the Slotine-Li regressor from
it.

A :class:`BodyGap` is the reality gap of :mod:`nacjax.plants.variation`: every moving
body's mass, centre of mass (in its frame) and inertia scaled by factors of a fixed
draw (:func:`draw_gap`), written into the plant's model at every tick as the payload
is. What is built from the model (a controller's model, the drive's gravity
feedforward, the network's training data) keeps the nominal arm.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax._mjx import mjx, with_cinert

N_PER_BODY = 10
# the upper triangle of a 3x3 inertia, in MuJoCo's order (xx, yy, zz, xy, xz, yz)
_TRIU = ([0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2])


def moving_bodies(model) -> np.ndarray:
    """The ids of the bodies that move with some joint (welded to a body other than
    the world): those whose parameters the dynamics see."""
    weld = np.asarray(model.body_weldid)
    return np.flatnonzero(weld > 0)


def _quat_to_mat(q):
    w, x, y, z = (q[..., i] for i in range(4))
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def body_parameters(model) -> jnp.ndarray:
    """``π`` ``(nbody, 10)`` of every body of ``model`` (an ``mjx.Model`` or
    ``mujoco.MjModel``), in each body's frame about its origin."""
    mass = jnp.asarray(model.body_mass, jnp.float32)
    c = jnp.asarray(model.body_ipos, jnp.float32)
    quat = jnp.asarray(model.body_iquat, jnp.float32)
    rot = _quat_to_mat(quat / jnp.linalg.norm(quat, axis=-1, keepdims=True))
    principal = jnp.asarray(model.body_inertia, jnp.float32)
    inertia = jnp.einsum("bij,bj,bkj->bik", rot, principal, rot)
    cc = jnp.sum(c * c, -1)[:, None, None]
    inertia = inertia + mass[:, None, None] * (cc * jnp.eye(3) - c[:, :, None] * c[:, None, :])
    return jnp.concatenate([mass[:, None], mass[:, None] * c, inertia[:, _TRIU[0], _TRIU[1]]], -1)


def feedforward_parameters(plant) -> jnp.ndarray:
    """``π`` ``(nbody, 10)`` of the arm a drive's feedforward knows: the plant's nominal
    model, its payload massless (the robot's model does not know what it carries)."""
    params = body_parameters(plant.model)
    if plant.payload_body >= 0:
        params = params.at[plant.payload_body].set(0.0)
    return params


def _sym(six):
    xx, yy, zz, xy, xz, yz = (six[..., i] for i in range(6))
    return jnp.stack(
        [jnp.stack([xx, xy, xz], -1), jnp.stack([xy, yy, yz], -1), jnp.stack([xz, yz, zz], -1)],
        -2,
    )


def cinert(model, data, params) -> jnp.ndarray:
    """MJX's composite-frame inertias ``(nbody, 10)`` of the bodies with parameters
    ``params`` ``(nbody, 10)``, at the pose of ``data`` (after ``mjx.com_pos``): each
    about its tree's centre of mass (MJX's frame point), in world axes — linear in
    ``params``."""
    params = jnp.asarray(params, jnp.float32)
    m, h, six = params[:, 0], params[:, 1:4], params[:, 4:]
    rot = data.xmat  # (nbody, 3, 3) body frame -> world
    r = data.xpos - data.subtree_com[np.asarray(model.body_rootid)]  # origin - frame point
    h_w = jnp.einsum("bij,bj->bi", rot, h)
    inertia = jnp.einsum("bij,bjk,blk->bil", rot, _sym(six), rot)
    eye = jnp.eye(3)
    hr = jnp.sum(h_w * r, -1)[:, None, None]
    rr = jnp.sum(r * r, -1)[:, None, None]
    outer = h_w[:, :, None] * r[:, None, :]
    inertia = (
        inertia
        + 2.0 * hr * eye
        - outer
        - jnp.swapaxes(outer, -1, -2)
        + m[:, None, None] * (rr * eye - r[:, :, None] * r[:, None, :])
    )
    first = h_w + m[:, None] * r
    return jnp.concatenate([inertia[:, _TRIU[0], _TRIU[1]], first, m[:, None]], -1)


def rigid_body_torque(model, data, params, qvel, qacc) -> jnp.ndarray:
    """``M(θ) θ̈ + C(θ, θ̇) θ̇ + G(θ)`` ``(nv,)`` of an arm with body parameters
    ``params`` at the pose of ``data`` (``mjx.com_pos`` done), velocity ``qvel`` and
    acceleration ``qacc`` (all dofs): linear in ``params``. The joints' armature is
    not in it (it is no body's)."""
    d = mjx.com_vel(model, data.replace(qvel=qvel, qacc=qacc))
    d = with_cinert(d, cinert(model, d, params))
    return mjx.rne(model, d, flg_acc=True).qfrc_bias


def bias_with(model, data, params) -> jnp.ndarray:
    """MuJoCo's bias force ``C(θ, θ̇) θ̇ + G(θ)`` of ``data`` (after ``mjx.com_vel``)
    for body parameters ``params`` in place of the model's."""
    return mjx.rne(model, with_cinert(data, cinert(model, data, params))).qfrc_bias


@struct.dataclass
class BodyGap:
    """Factors on each body's inertial parameters (``1``: as in the model).

    Attributes:
      mass: ``(nbody,)`` on ``body_mass``.
      com: ``(nbody, 3)`` on ``body_ipos`` (the centre of mass in the body's frame).
      inertia: ``(nbody,)`` on all three principal moments (one factor keeps them a
        physical inertia).
    """

    mass: jnp.ndarray
    com: jnp.ndarray
    inertia: jnp.ndarray


def no_gap(model) -> BodyGap:
    nb = int(np.asarray(model.body_mass).shape[0])
    return BodyGap(
        mass=np.ones(nb, np.float32),
        com=np.ones((nb, 3), np.float32),
        inertia=np.ones(nb, np.float32),
    )


def draw_gap(model, size: float, seed: int, keep=()) -> BodyGap:
    """A fixed draw of a reality gap: every moving body's mass, centre-of-mass
    coordinates and inertia scaled by independent factors ``U(1 − size, 1 + size)``
    (NumPy's generator with ``seed``, the same on every machine); the bodies of
    ``keep`` (the payload, whose mass a variation sets) unchanged. ``size`` 0: none."""
    if not (0.0 <= size < 1.0):
        raise ValueError(f"gap size must be in [0, 1), got {size}")
    nb = int(np.asarray(model.body_mass).shape[0])
    rng = np.random.default_rng(int(seed))
    mass = rng.uniform(1 - size, 1 + size, nb)
    com = rng.uniform(1 - size, 1 + size, (nb, 3))
    inertia = rng.uniform(1 - size, 1 + size, nb)
    fixed = np.ones(nb, bool)
    fixed[moving_bodies(model)] = False
    fixed[[k for k in keep if k >= 0]] = True
    mass[fixed], com[fixed], inertia[fixed] = 1.0, 1.0, 1.0
    f = np.float32
    return BodyGap(mass=mass.astype(f), com=com.astype(f), inertia=inertia.astype(f))


def gapped_fields(model, gap: BodyGap) -> dict:
    """The model fields of ``model`` under ``gap`` (``body_mass``, ``body_ipos``,
    ``body_inertia``)."""
    return {
        "body_mass": model.body_mass * gap.mass,
        "body_ipos": model.body_ipos * gap.com,
        "body_inertia": model.body_inertia * gap.inertia[:, None],
    }
