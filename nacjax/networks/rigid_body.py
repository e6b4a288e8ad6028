"""Slotine-Li's regressor: the arm's inertial parameters, adapted through the command.

For a flexible-joint plant commanded by motor position (:mod:`nacjax.networks.exact`),
the command that makes the link follow ``(θ̇_r, θ̈_r)`` at ``(θ, θ̇)`` is

    θ_m = θ + K⁻¹ (Y_r(θ, θ̇, θ̇_r, θ̈_r) π + D θ̇_r − P(θ) − f(θ̇_r) − g b₀(θ, θ̇)) + (τ + L dt) θ̇_r

with ``Y_r π = M(θ) θ̈_r + C(θ, θ̇) θ̇_r + G(θ)`` linear in the inertial parameters ``π``
(10 per moving body, :mod:`nacjax.plants.inertial`) and the rest known: the joints'
damping and the servo's ``K_d`` (``D``), the springs of the joints (``P``), the drive's
friction ``f``, its gravity feedforward ``g b₀`` (the nominal arm's bias force, as the
drive computes it) and the servo's lead (Slotine & Li 1987, in the paper's command
channel). :class:`RigidBodyRegressor` is that as a network for
:func:`~nacjax.controllers.neural_adaptive`: ``regressor`` is the command's ``K⁻¹ Y_r``
(columns scaled, below) and ``known`` the rest, so eq. 6 with it is Slotine-Li's
controller.

The law takes ``law_regressor``, ``Y_r`` itself in N·m (``law_units``: ``K``, the rows'
factor from the command's regressor to the law's), so that eq. 7 with it is Slotine-Li's
law ``π̂̇ = −Γ Y_rᵀ s``: its Lyapunov function ``V = ½ sᵀ M s + ½ π̃ᵀ Γ⁻¹ π̃`` has the
cross term ``sᵀ Y_r π̃``, which the law cancels only in the torque's units (with the
command's ``K⁻¹ Y_r`` it would be ``−Γ Y_rᵀ K⁻¹ s``, each joint's error weighted by its
spring's compliance). The command channel is the departure of a flexible joint: the
proof is the rigid arm's, for the torque ``K (θ_m − θ)`` the spring applies, which is
``Y_r π̂`` plus the known torques only where the motor is at its command (the drive's
lag met by the lead above, to first order). A law that learns from its prediction
error (Slotine & Li 1989) gets it in N·m too: ``W`` the law's regressor at the measured
motion and ``y`` ``K`` times the applied command less the known part, the spring's
torque as the command implies it (no torque is measured; the motor taken at its
command, as above).

``C(θ, θ̇) θ̇_r`` is the Christoffel form, symmetric in its two velocities, so

    Y_r = Y(θ, 0, θ̈_r) + ¼ [Y(θ, θ̇ + θ̇_r, 0) − Y(θ, θ̇ − θ̇_r, 0)]

with ``Y(θ, v, a) π = M a + C(θ, v) v + G`` MuJoCo's inverse dynamics (not
``Y(θ, θ̇_r, θ̈_r)``, whose Coriolis term is ``C(θ, θ̇_r) θ̇_r``: the Lyapunov argument
needs ``Ṁ − 2C`` skew, which holds for the Christoffel ``C(θ, θ̇)``).

The parameters are adapted in units of their nominal size: ``â = π / scale``, the
columns of ``Y_r`` multiplied by ``scale`` (each parameter's nominal magnitude, at
least 0.1 kg, 0.01 kg·m or 0.001 kg·m²), so one scalar ``P`` means a like rate for a
mass and an inertia, and ``â = 1`` (0 for a massless payload) is the nominal arm. With
``S = diag(scale)`` the law's regressor is ``Y_r S`` and ``â̇ = −P S Y_rᵀ s``, which is
``π̂̇ = S â̇ = −P S² Y_rᵀ s``: Slotine-Li's law with the diagonal gain ``Γ = P S²``
(each parameter's rate in proportion to its nominal size squared), whose ``½ π̃ᵀ Γ⁻¹ π̃``
is ``½ ãᵀ P⁻¹ ã``; the scale changes the gain, not the cancellation.

With ``friction`` (``'rigid-body-friction'``) each joint's friction is adapted too:
two more columns per joint, viscous ``θ̇_r`` and Coulomb ``tanh(θ̇_r / v_ε)`` (the
drive's smoothing velocity), each in units of the joint's nominal level (its damping,
its Coulomb loss; at least 0.1 N·m·s/rad and 0.1 N·m), their parameters starting at 0:
the nominal friction stays in the known part and ``â`` is its change (1: doubled).
The joint friction is linear in those two, so the regressor stays linear and the law
and its proof are unchanged (Slotine & Li 1991, §9.2, friction among the parameters).

With ``springs`` as well (``'rigid-body-plus'``) one more column per joint takes its
spring's error: a spring ``K' = K / (1 + δ)`` needs the command's torque part times
``1 + δ``, which the inertial parameters give for the rigid-body torque (times ``1 +
δ``) but not for the known torque. The column is that known torque (in units of
:data:`SPRING_UNIT` of it), its parameter ``δ / SPRING_UNIT`` starting at 0: where
every spring is softer alike, the basis holds the softer arm's command exactly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from nacjax._mjx import mjx
from nacjax.networks.regressor import NetworkParams
from nacjax.plants import inertial
from nacjax.plants.friction import friction_torque
from nacjax.plants.joints import actuated_dofs
from nacjax.precision import full_precision

RIGID_BODY = "rigid-body"  # what ``controller.network`` names it
RIGID_BODY_FRICTION = "rigid-body-friction"  # the same with each joint's friction adapted
RIGID_BODY_PLUS = "rigid-body-plus"  # friction and each joint's spring error adapted too
RIGID_BODIES = (RIGID_BODY, RIGID_BODY_FRICTION, RIGID_BODY_PLUS)
# a spring column's unit: 3 % of the joint's known torque, set by hand (of 0.01, 0.03
# and 0.1, tried on the servo arm's training reference 301 alone; those trial runs are not
# kept as a record)
SPRING_UNIT = 0.03
# the smallest scale of a mass, a first moment and an inertia entry
_FLOORS = (0.1, 0.01, 0.001)


def gravity_compensated(model) -> bool:
    """Whether the MuJoCo ``model`` compensates gravity (``gravcomp``): its torque then
    depends on the inertial parameters this regressor adapts, so the regressor does not
    apply."""
    return bool(model.flg_gravcomp) or bool(np.any(np.asarray(model.body_gravcomp) > 0))


class RigidBodyRegressor:
    """``Y = K⁻¹ Y_r(θ, θ̇₂, θ̇₁, θ̈) diag(scale)`` ``(n, 10 B)`` and the known part of
    the command, over the ``B`` moving bodies of ``plant`` (its payload among them); the
    law's regressor ``Y_r diag(scale)`` (``law_regressor``, N·m) is ``law_units = K``
    times the command's, row by row."""

    uses_mjx = True  # its program compiles with the MJX settings of nacjax.jit
    learnable = False  # no internal weights: the slow loop has nothing to update

    def __init__(self, plant, friction: bool = False, springs: bool = False):
        m = plant.model
        if gravity_compensated(m):
            raise ValueError(
                f"{plant.path}: gravity compensation depends on the inertial parameters; "
                "the rigid-body regressor needs a model without gravcomp"
            )
        self._model = m
        self.bodies = inertial.moving_bodies(m)
        self._dofs = actuated_dofs(m)
        self._stiffness = plant.stiffness
        # the law's regressor is the command's times K, row by row (N·m per rad)
        self.law_units = jnp.asarray(plant.stiffness, jnp.float32)
        damping = np.asarray(m.dof_damping)[self._dofs] + np.asarray(plant.servo_damping)
        self._damping = jnp.asarray(damping, jnp.float32)
        self._armature = jnp.asarray(np.asarray(m.dof_armature)[self._dofs], jnp.float32)
        self._springs = bool(np.any(np.asarray(m.jnt_stiffness) > 0))
        self.drive = plant.drive
        self._timestep = plant.timestep
        self.n_joints = plant.n_joints
        nominal = np.asarray(inertial.body_parameters(m))[self.bodies]
        floors = np.repeat(np.asarray(_FLOORS), (1, 3, 6))
        self.scale = np.maximum(np.abs(nominal), floors).astype(np.float32)  # (B, 10)
        self.a_nominal = (nominal / self.scale).reshape(-1).astype(np.float32)
        self.n_rigid = self.a_nominal.size
        self.friction = friction
        if friction:  # viscous and Coulomb per joint, in units of their nominal levels
            losses = plant.drive.losses if plant.drive is not None else None
            n = plant.n_joints
            viscous = np.asarray(m.dof_damping)[self._dofs]  # the joint's, not the servo's
            coulomb = np.zeros(n)
            if losses is not None:
                viscous = viscous + np.asarray(losses.viscous)
                coulomb = np.asarray(losses.coulomb)
            self._eps = 0.05 if losses is None else np.asarray(losses.smoothing_velocity)
            self._eps = jnp.asarray(np.broadcast_to(self._eps, (n,)), jnp.float32)
            self._friction_scale = jnp.asarray(
                np.stack([np.maximum(viscous, 0.1), np.maximum(coulomb, 0.1)]),
                jnp.float32,
            )  # (2, n)
            self.a_nominal = np.concatenate([self.a_nominal, np.zeros(2 * n)])
            self.a_nominal = self.a_nominal.astype(np.float32)
        self.springs = springs
        if springs:  # a compliance error per joint, starting at 0
            self.a_nominal = np.concatenate([self.a_nominal, np.zeros(plant.n_joints, np.float32)])
        self.n_features = self.a_nominal.size

    def _at(self, q):
        m = self._model
        d = mjx.make_data(m)
        d = d.replace(qpos=d.qpos.at[self._dofs].set(q))
        return mjx.com_pos(m, mjx.kinematics(m, d))

    def _vector(self, x):
        return jnp.zeros(self._model.nv, jnp.float32).at[self._dofs].set(x)

    def _params(self, a):
        """``π`` ``(nbody, 10)`` of the scaled parameters ``a`` ``(10 B,)``."""
        nb = int(np.shape(self._model.body_mass)[0])
        pi = jnp.reshape(a, self.scale.shape) * self.scale
        return jnp.zeros((nb, inertial.N_PER_BODY), jnp.float32).at[self.bodies].set(pi)

    @full_precision
    def slotine_li_torque(self, a, q, qd, qd_r, qdd_r):
        """``Y_r(θ, θ̇, θ̇_r, θ̈_r) π`` ``(n,)`` for the scaled parameters ``a``: linear in ``a``."""
        m, d = self._model, self._at(q)
        pi = self._params(a)
        zero = jnp.zeros(m.nv, jnp.float32)
        v, w = self._vector(qd), self._vector(qd_r)

        def rbt(vel, acc):
            return inertial.rigid_body_torque(m, d, pi, vel, acc)[self._dofs]

        return rbt(zero, self._vector(qdd_r)) + 0.25 * (rbt(v + w, zero) - rbt(v - w, zero))

    def law_regressor(self, regressor_params, qd1, q, qd2, qdd):
        """``Y_r(θ = q, θ̇ = qd2, θ̇_r = qd1, θ̈_r = qdd)`` with scaled columns, ``(n, N)``,
        N·m: the regressor Slotine-Li's law takes."""
        del regressor_params
        a0 = jnp.zeros(self.n_rigid, jnp.float32)
        Y = jax.jacrev(lambda a: self.slotine_li_torque(a, q, qd2, qd1, qdd))(a0)
        columns = [Y]
        if self.friction:
            viscous, coulomb = self._friction_scale
            columns += [jnp.diag(viscous * qd1), jnp.diag(coulomb * jnp.tanh(qd1 / self._eps))]
        if self.springs:  # each joint's known torque, in units of SPRING_UNIT of it
            tau, _ = self._known_parts(qd1, q, qd2, qdd)
            columns.append(jnp.diag(SPRING_UNIT * tau))
        return jnp.concatenate(columns, axis=1) if len(columns) > 1 else Y

    def regressor(self, regressor_params, qd1, q, qd2, qdd):
        """``K⁻¹ Y_r(θ = q, θ̇ = qd2, θ̇_r = qd1, θ̈_r = qdd)`` with scaled columns, ``(n, N)``:
        the command's."""
        Y = self.law_regressor(regressor_params, qd1, q, qd2, qdd)
        return Y / self._stiffness[:, None]

    def known(self, regressor_params, qd1, q, qd2, qdd):
        """The command's part that the inertial parameters do not enter, ``(n,)``."""
        del regressor_params
        tau, cmd = self._known_parts(qd1, q, qd2, qdd)
        return cmd + tau / self._stiffness

    @full_precision
    def _known_parts(self, qd1, q, qd2, qdd):
        """``(τ, θ + lead)``: the known torque (N·m) and the command's known positions."""
        tau = self._damping * qd1 + self._armature * qdd
        m = self._model
        if self._springs:
            d = mjx.passive(m, self._at(q))
            tau = tau - d.qfrc_passive[self._dofs]
        cmd = q
        if self.drive is not None:
            dr = self.drive
            tau = tau - friction_torque(dr.losses, qd1)
            # the drive's feedforward: the nominal arm (its payload massless in the model)
            d = mjx.com_vel(m, self._at(q).replace(qvel=self._vector(qd2)))
            tau = tau - dr.gravity_ff * mjx.rne(m, d).qfrc_bias[self._dofs]
            cmd = cmd + (dr.servo_tau + dr.latency_steps * self._timestep) * qd1
        return tau, cmd

    def apply(self, params: NetworkParams, qd1, q, qd2, qdd):
        Y = self.regressor(params.regressor, qd1, q, qd2, qdd)
        return Y @ params.a + self.known(params.regressor, qd1, q, qd2, qdd)


def rigid_body_model(
    plant, friction: bool = False, springs: bool = False
) -> tuple[RigidBodyRegressor, NetworkParams]:
    """``(network, params)`` of Slotine-Li's regressor on ``plant`` (``friction``: each
    joint's friction adapted too; ``springs``: each joint's spring error), ``â`` the
    nominal arm's parameters."""
    net = RigidBodyRegressor(plant, friction, springs)
    return net, NetworkParams(regressor={}, a=jnp.asarray(net.a_nominal))
