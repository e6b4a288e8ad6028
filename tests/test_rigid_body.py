"""The inertial parameters, the Slotine-Li regressor and the reality gap, against
MuJoCo C: its inverse dynamics (``mj_rne``), its mass matrix (``mj_fullM``, whose
finite differences give the Christoffel symbols) and its stepping of a perturbed model."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from reference import mujoco_c_rollout, sinusoid_commands

import nacjax
from nacjax import adaptation, controllers, networks, plants
from nacjax._mjx import mjx
from nacjax.plants import inertial


def _mj_model(plant, gap=None):
    """The plant's MuJoCo C model (static bodies fused, as the plant's), under ``gap``."""
    m = plants.load_mjmodel(plant.path)
    if gap is not None:
        for name, value in inertial.gapped_fields(plant.model, gap).items():
            getattr(m, name)[:] = np.asarray(value, np.float64)
    return m


def _mj_rne(m, q, v, a):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q, v
    mujoco.mj_forward(m, d)
    d.qacc[:] = a
    out = np.zeros(m.nv)
    mujoco.mj_rne(m, d, 1, out)
    return out


def _full_m(m, q):
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


def _christoffel(m, q, v, w, h=1e-6):
    """``Γ(v, w)_i = Σ_jk ½ (∂_k M_ij + ∂_j M_ik − ∂_i M_jk) v_j w_k`` from central
    differences of MuJoCo C's mass matrix (float64)."""
    n = m.nv
    dM = np.stack(
        [(_full_m(m, q + h * e) - _full_m(m, q - h * e)) / (2 * h) for e in np.eye(n)]
    )  # dM[k] = ∂M/∂q_k
    gamma = 0.5 * (
        np.einsum("kij->ijk", dM) + np.einsum("jik->ijk", dM) - np.einsum("ijk->ijk", dM)
    )
    return np.einsum("ijk,j,k->i", gamma, v, w)


@pytest.fixture(scope="module")
def arm():
    plant = plants.baxter()
    net, params = networks.rigid_body_model(plant)
    at = jax.jit(
        lambda q: mjx.com_pos(
            plant.model, mjx.kinematics(plant.model, mjx.make_data(plant.model).replace(qpos=q))
        )
    )
    torque = jax.jit(lambda d, pi, v, a: inertial.rigid_body_torque(plant.model, d, pi, v, a))
    y_r = jax.jit(lambda q, qd, qd_r, qdd_r: net.regressor({}, qd_r, q, qd, qdd_r))
    return plant, net, params, at, torque, y_r


def _states(seed, n=7):
    return np.random.default_rng(seed).normal(size=(3, n))


@pytest.mark.parametrize("seed", [0, 1])
def test_torque_is_mujoco_inverse_dynamics(arm, seed):
    """``Y(θ, θ̇, θ̈) π`` for the nominal arm and for a perturbed one (every body's
    mass, centre of mass and inertia changed) is MuJoCo C's ``mj_rne`` of that arm."""
    plant, _, _, at, torque, _ = arm
    q, v, a = _states(seed)
    d = at(jnp.asarray(q, jnp.float32))
    f = jnp.float32
    for gap in (None, inertial.draw_gap(plant.model, 0.3, seed + 5)):
        m = _mj_model(plant, gap)
        tau = torque(d, inertial.body_parameters(m), jnp.asarray(v, f), jnp.asarray(a, f))
        ref = _mj_rne(m, q, v, a)
        assert np.abs(np.asarray(tau) - ref).max() < 1e-5 * max(1.0, np.abs(ref).max())


def test_regressor_is_linear_and_slotine_li(arm):
    """``K Y_r â`` is ``M θ̈_r + C(θ, θ̇) θ̇_r + G`` of MuJoCo C with the Christoffel
    ``C`` (finite differences of ``mj_fullM``), not MuJoCo's ``C(θ, θ̇_r) θ̇_r``; and
    ``Ṁ − 2C`` is skew-symmetric."""
    plant, net, params, _, _, y_r = arm
    m = _mj_model(plant)
    q, qd, qdd_r = _states(3)
    qd_r = np.random.default_rng(4).normal(size=7)
    K = np.asarray(plant.stiffness, np.float64)
    f = jnp.float32
    Y = np.asarray(y_r(*(jnp.asarray(x, f) for x in (q, qd, qd_r, qdd_r))), np.float64)
    got = K * (Y @ np.asarray(params.a, np.float64))
    g = _mj_rne(m, q, np.zeros(7), np.zeros(7))
    M = _full_m(m, q)
    want = M @ qdd_r + _christoffel(m, q, qd, qd_r) + g
    scale = np.abs(want).max()
    assert np.abs(got - want).max() < 2e-4 * scale
    # MuJoCo's own Coriolis term at the reference velocity differs (the trap)
    wrong = _mj_rne(m, q, qd_r, qdd_r)
    assert np.abs(wrong - want).max() > 100 * np.abs(got - want).max()
    # the regressor is linear in â: twice the parameters, twice the torque
    assert np.allclose(K * (Y @ (2 * np.asarray(params.a))), 2 * got, rtol=1e-5, atol=1e-6)
    # skew symmetry of Ṁ − 2C(θ, θ̇), C's columns Γ(θ̇, e_k)
    C = np.stack([_christoffel(m, q, qd, e) for e in np.eye(7)], axis=1)
    h = 1e-6
    Mdot = (_full_m(m, q + h * qd) - _full_m(m, q - h * qd)) / (2 * h)
    N = Mdot - 2 * C
    assert np.abs(N + N.T).max() < 1e-6 * np.abs(N).max()


def test_friction_columns_are_mujocos_joint_damping_and_a_coulomb_sign(arm):
    """``'rigid-body-friction'``: the rigid-body columns unchanged, then per joint a
    viscous column whose unit parameter adds the joint's own damping once more
    (``Y_v 1`` is MuJoCo C's ``qfrc_passive`` of the arm with its damping doubled, less
    the nominal's) and a Coulomb column ``0.1 N·m · tanh(θ̇_r / 0.05)`` (Baxter's drive
    has no Coulomb loss: the floor); at its starting parameters (friction's 0) the
    command is Slotine-Li's."""
    plant, net, params, _, _, _ = arm
    fnet, fparams = networks.rigid_body_model(plant, friction=True)
    q, qd, qdd_r = _states(6)
    qd_r = np.random.default_rng(7).normal(size=7)
    f = jnp.float32
    at = tuple(jnp.asarray(x, f) for x in (qd_r, q, qd, qdd_r))
    Y = np.asarray(fnet.law_regressor({}, *at), np.float64)
    R = net.n_features
    assert Y.shape == (7, R + 14) and fnet.n_features == R + 14
    np.testing.assert_allclose(
        Y[:, :R], np.asarray(net.law_regressor({}, *at)), rtol=1e-6, atol=1e-7
    )

    def damping_force(m):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = q, qd_r
        mujoco.mj_forward(m, d)
        return d.qfrc_passive.copy()  # springs and damping: the difference is the damping

    m = _mj_model(plant)
    doubled = _mj_model(plant)
    doubled.dof_damping[:] *= 2
    want = -(damping_force(doubled) - damping_force(m))
    np.testing.assert_allclose(Y[:, R : R + 7] @ np.ones(7), want, rtol=1e-5)
    assert np.allclose(np.diag(np.diag(Y[:, R : R + 7])), Y[:, R : R + 7])  # per joint
    np.testing.assert_allclose(Y[:, R + 7 :] @ np.ones(7), 0.1 * np.tanh(qd_r / 0.05), rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(fparams.a[R:]), 0.0)
    cmd = lambda n, p: np.asarray(n.apply(p, *at))  # noqa: E731
    np.testing.assert_allclose(cmd(fnet, fparams), cmd(net, params), rtol=1e-6, atol=1e-6)


def test_a_spring_column_gives_the_command_of_the_softer_spring(arm):
    """``'rigid-body-plus'``: one more column per joint, ``SPRING_UNIT`` of its known
    torque (the part the inertial parameters do not enter) in the law's units. Every
    spring softer, ``K' = 0.85 K``: the inertial parameters times ``K/K'`` and each spring
    parameter ``(K/K' − 1) / SPRING_UNIT`` give the command Slotine-Li's regressor gives on the softer
    arm, to float32 rounding: the springs' error is in the basis, linearly."""
    plant = arm[0]
    plus, pp = networks.rigid_body_model(plant, friction=True, springs=True)
    assert plus.n_features == networks.rigid_body_model(plant, friction=True)[0].n_features + 7
    q, qd, qdd_r = _states(8)
    qd_r = np.random.default_rng(9).normal(size=7)
    at = tuple(jnp.asarray(x, jnp.float32) for x in (qd_r, q, qd, qdd_r))
    soft, sp = networks.rigid_body_model(plant.replace(stiffness=plant.stiffness * 0.85), True)
    a = np.asarray(pp.a).copy()
    a[: plus.n_rigid] /= 0.85
    a[-7:] = (1 / 0.85 - 1) / networks.rigid_body.SPRING_UNIT
    want = np.asarray(soft.apply(sp, *at), np.float64)
    got = np.asarray(plus.apply(pp.replace(a=jnp.asarray(a)), *at), np.float64)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    nominal = np.asarray(plus.apply(pp, *at), np.float64)
    assert np.abs(nominal - want).min() > 100 * np.abs(got - want).max()


def test_slotine_li_law_is_in_the_torque_units(arm):
    """One jitted step of Slotine-Li's controller on Baxter: the law is
    ``â̇ = −P Y_rᵀ s`` with ``Y_r = K Y`` the torque's regressor (``K Y â`` is MuJoCo C's
    ``M θ̈_r + C θ̇_r + G``, above), while the command is ``Y â`` plus the known part,
    ``Y = K⁻¹ Y_r`` (the flexible joint's command channel); by hand in numpy. With the
    command's ``K⁻¹`` in the law (``−P Y_rᵀ K⁻¹ s``) the step would differ by far more
    than the tolerance: Baxter's springs are 843 and 250 N·m/rad."""
    plant, net, params, _, _, _ = arm
    dt, P = 0.01, 20.0
    ctrl = controllers.neural_adaptive(net, switching="saturation", dt=dt)
    lam = np.asarray([3.0, 6.0, 3.0, 20.0, 10.0, 10.0, 10.0])  # the paper's Λ
    gains = controllers.Gains(
        pd=controllers.pd_gains(7),
        adaptive=controllers.adaptive_gains(7, lam=lam, ks=0.05, k=0.0),
        adaptation=adaptation.adaptation_gains(P=P),
    )
    rng = np.random.default_rng(5)
    q, qd, rq, rqd, rqdd = (0.3 * rng.normal(size=7) for _ in range(5))
    f = jnp.float32
    state = ctrl.init(params.a, jnp.asarray(q, f))
    ref = controllers.Reference(*(jnp.asarray(x, f) for x in (rq, rqd, rqdd)))

    @jax.jit
    def step(q, qd):
        cmd, new, info = ctrl.step(gains, {}, state, q, qd, ref)
        s = info.signals
        at = (s.qd_r, q, qd, s.qdd_r)
        return cmd, new.a_hat, net.regressor({}, *at), net.known({}, *at), s.s

    cmd, a_next, Y, known, s = (
        np.asarray(x, np.float64) for x in step(jnp.asarray(q, f), jnp.asarray(qd, f))
    )
    np.testing.assert_allclose(s, qd - rqd + lam * (q - rq), rtol=1e-5, atol=1e-6)
    K = np.asarray(plant.stiffness, np.float64)
    a = np.asarray(params.a, np.float64)
    Y_r = K[:, None] * Y
    want = a - dt * P * Y_r.T @ s
    step_err = np.abs(a_next - want).max()
    assert step_err < 1e-4 * np.abs(want - a).max()
    np.testing.assert_allclose(cmd, Y @ a + known - 0.05 * s, rtol=1e-5, atol=1e-5)
    k_weighted = a - dt * P * Y.T @ s  # the law with the command's K⁻¹
    assert np.abs(k_weighted - want).max() > 100 * step_err


def test_gap_steps_as_mujoco_c_on_the_perturbed_arm(baxter):
    """A variation with a reality gap steps as MuJoCo C on a model with the gap's
    masses, centres of mass and inertias; without the gap the arm moves otherwise."""
    gap = inertial.draw_gap(baxter.model, 0.2, 7, keep=(baxter.payload_body,))
    n_ticks = 100
    cmd = sinusoid_commands(
        7, n_ticks, baxter.control_dt, amplitude=0.4, seed=3, ranges=np.asarray(baxter.joint_range)
    )
    run = nacjax.jit(lambda v, s, u: plants.rollout(baxter, v, s, u))
    state = plants.reset(baxter, cmd[0])
    _, meas = run(plants.nominal(baxter, gap=gap), state, jnp.asarray(cmd))
    m = _mj_model(baxter, gap)
    q_ref, _ = mujoco_c_rollout(baxter.path, cmd, baxter.n_substeps, qpos0=cmd[0], model=m)
    q_nom, _ = mujoco_c_rollout(baxter.path, cmd, baxter.n_substeps, qpos0=cmd[0])
    err = np.abs(np.asarray(meas.q) - q_ref).max()
    assert err < 1e-5
    assert np.abs(q_nom - q_ref).max() > 100 * err


def test_gap_draw_is_fixed_and_spares_the_payload(baxter):
    a = inertial.draw_gap(baxter.model, 0.2, 11, keep=(baxter.payload_body,))
    b = inertial.draw_gap(baxter.model, 0.2, 11, keep=(baxter.payload_body,))
    assert all(
        np.array_equal(x, y)
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True)
    )
    moving = inertial.moving_bodies(baxter.model)
    arm = [i for i in moving if i != baxter.payload_body]
    mass = np.asarray(a.mass)
    assert np.all(np.abs(mass[arm] - 1) <= 0.2) and np.std(mass[arm]) > 0.02
    assert mass[baxter.payload_body] == 1.0 and mass[0] == 1.0
    with pytest.raises(ValueError, match="gap size"):
        inertial.draw_gap(baxter.model, 1.5, 0)
