"""MJX plant stepping against MuJoCo C on the same model and commands."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference import mujoco_c_rollout, sinusoid_commands

import nacjax
from nacjax import plants

# MJX runs in float32, MuJoCo C in float64; both integrate the same equations with
# the same integrator, so they differ by float32 rounding only: measured ~2e-7 rad
# and ~2e-5 rad/s over 1.5 s of arm motion. The tolerances leave 30x margin for
# other CPUs and GPUs; a wrong mass, spring, friction or event time moves the
# trajectory by orders of magnitude more (the event test checks that it does).
Q_TOL = 1e-5
QD_TOL = 5e-4
# With friction the smooth sign has a steep slope near zero velocity, which
# amplifies rounding where a joint reverses (measured up to ~5e-5 rad); 4x margin.
Q_TOL_FRICTION = 2e-4
QD_TOL_FRICTION = 1e-2


def _run(plant, rollout_fn, commands, variation, qpos0=None):
    state = plants.reset(plant, qpos0)
    _, meas = rollout_fn(variation, state, jnp.asarray(commands))
    return np.asarray(meas.q), np.asarray(meas.qd)


@pytest.fixture(scope="module")
def baxter_case(baxter):
    n_ticks = 150
    ranges = np.asarray(baxter.joint_range)
    cmd = sinusoid_commands(7, n_ticks, baxter.control_dt, amplitude=0.4, seed=3, ranges=ranges)
    return cmd, cmd[0]


def test_baxter_matches_mujoco_c(baxter, baxter_rollout, baxter_case):
    cmd, q0 = baxter_case
    v = plants.nominal(baxter)
    q, qd = _run(baxter, baxter_rollout, cmd, v, q0)
    q_ref, qd_ref = mujoco_c_rollout(baxter.path, cmd, baxter.n_substeps, qpos0=q0)
    assert np.abs(q - q_ref).max() < Q_TOL
    assert np.abs(qd - qd_ref).max() < QD_TOL
    assert np.abs(q_ref - q_ref[0]).max() > 0.1  # the arm really moved


def test_baxter_events_match_mujoco_c(baxter, baxter_rollout, baxter_case):
    """Payload attached, friction switched and springs scaled mid-run, same in both."""
    cmd, q0 = baxter_case
    fb = (0.2, 0.1, 0.1, 1.0, 0.05)
    fa = (0.4, 0.3, 0.6, 0.1, 0.05)
    scale = np.linspace(0.9, 1.1, 7)
    v = plants.nominal(
        baxter,
        payload_mass=1.5,
        payload_time=0.5,
        stiffness_scale=scale,
        friction_before=plants.stribeck(7, *fb),
        friction_after=plants.stribeck(7, *fa),
        friction_switch_time=0.8,
    )
    q, qd = _run(baxter, baxter_rollout, cmd, v, q0)
    q_ref, qd_ref = mujoco_c_rollout(
        baxter.path,
        cmd,
        baxter.n_substeps,
        qpos0=q0,
        payload_mass=1.5,
        payload_time=0.5,
        friction_before=fb,
        friction_after=fa,
        switch_time=0.8,
        stiffness_scale=scale,
    )
    assert np.abs(q - q_ref).max() < Q_TOL_FRICTION
    assert np.abs(qd - qd_ref).max() < QD_TOL_FRICTION
    q_plain, _ = mujoco_c_rollout(baxter.path, cmd, baxter.n_substeps, qpos0=q0)
    assert np.abs(q_plain - q_ref).max() > 10 * Q_TOL  # the events matter


def test_pendulum_matches_mujoco_c(pendulum, pendulum_rollout):
    cmd = sinusoid_commands(1, 200, pendulum.control_dt, amplitude=1.0, seed=1)
    f = (0.1, 0.2, 0.2, 1.0, 0.01)
    v = plants.nominal(pendulum, friction_before=plants.stribeck(1, *f))
    q, qd = _run(pendulum, pendulum_rollout, cmd, v)
    q_ref, qd_ref = mujoco_c_rollout(pendulum.path, cmd, pendulum.n_substeps, friction_before=f)
    assert np.abs(q - q_ref).max() < Q_TOL_FRICTION
    assert np.abs(qd - qd_ref).max() < QD_TOL_FRICTION


def _stacked(trees):
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


@pytest.fixture(scope="module")
def baxter_batches(baxter):
    """Jitted batches of three Baxter rollouts ``(variations, states, commands) ->
    (state, meas)``, every argument batched: ``plain`` is ``jax.vmap`` (every substep
    ``mjx.step``), ``skipping`` is ``vmap_rollouts`` with the idle limit rows skipped.
    One program each, shared by the tests below (same shapes: the 150 ticks of
    ``baxter_case``; the batch properties do not depend on the horizon, and the scan
    compiles once whatever its length)."""
    from nacjax.plants.idle_limits import vmap_rollouts

    def rollout(v, s, u):
        return plants.rollout(baxter, v, s, u)

    plain = nacjax.jit(jax.vmap(rollout))
    skipping = nacjax.jit(vmap_rollouts(rollout, skip_idle_limits=True))
    return plain, skipping


def test_batch_of_variants_equals_each_alone(baxter, baxter_rollout, baxter_case, baxter_batches):
    cmd, q0 = baxter_case
    cmd = jnp.asarray(cmd)
    vs = [
        plants.nominal(baxter),
        plants.nominal(baxter, payload_mass=2.0, payload_time=0.1),
        plants.nominal(
            baxter, stiffness_scale=0.7, friction_before=plants.viscous_coulomb(7, 0.5, 0.3)
        ),
    ]
    batched = plants.stack(vs)
    state = plants.reset(baxter, q0)
    _, meas = baxter_batches[0](batched, _stacked([state] * 3), jnp.stack([cmd] * 3))
    q_b = np.asarray(meas.q)
    assert q_b.shape == (3, len(cmd), 7)
    for i, v in enumerate(vs):
        _, alone = baxter_rollout(v, state, cmd)
        np.testing.assert_allclose(q_b[i], np.asarray(alone.q), atol=1e-5)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.abs(q_b[i] - q_b[j]).max() > 1e-3


def test_randomize_gives_batched_variations(baxter):
    batched, in_axes = plants.randomize(baxter, jax.random.PRNGKey(0), 8)
    assert plants.batch_size(batched) == 8
    assert batched.stiffness_scale.shape == (8, 7)
    assert jax.tree_util.tree_structure(in_axes) == jax.tree_util.tree_structure(batched)
    assert float(jnp.std(batched.payload_mass)) > 0


def test_payload_schedule_changes_the_mass_at_each_event(baxter):
    """A schedule of three payloads: none before the first, then each from its time on."""
    times, masses = [1.0, 2.5, 4.0], [0.6, 0.0, 1.2]
    v = plants.nominal(baxter, payload_mass=masses, payload_time=times)

    def expected(t):  # piecewise constant, written out
        return 0.0 if t < 1.0 else 0.6 if t < 2.5 else 0.0 if t < 4.0 else 1.2

    ts = np.array([0.0, 0.999, 1.0, 2.0, 2.5, 3.9, 4.0, 100.0], np.float32)
    got = jax.vmap(lambda t: plants.model_at(baxter, v, t).body_mass[baxter.payload_body])(ts)
    np.testing.assert_allclose(np.asarray(got), [expected(t) for t in ts], rtol=1e-6)
    # a one-event schedule is the scalar form
    one = plants.nominal(baxter, payload_mass=[0.6], payload_time=[1.0])
    scalar = plants.nominal(baxter, payload_mass=0.6, payload_time=1.0)
    for t in ts:
        assert float(plants.payload_at(one, t)) == float(plants.payload_at(scalar, t))
    batched, _ = plants.randomize(baxter, jax.random.PRNGKey(1), 4, base=v)
    assert batched.payload_mass.shape == (4, 3) and plants.batch_size(batched) == 4


def test_payload_inertia_is_mujocos_solid_sphere_and_time_starts_at_zero(baxter):
    """The payload's inertia is what MuJoCo's compiler gives a solid sphere of that
    mass and the plant's payload radius; a reset plant is at time 0."""
    import mujoco

    r, m = float(baxter.payload_radius), 1.5
    sphere = mujoco.MjModel.from_xml_string(
        f'<mujoco><worldbody><body><freejoint/><geom type="sphere" size="{r}" mass="{m}"/>'
        "</body></worldbody></mujoco>"
    )
    v = plants.nominal(baxter, payload_mass=m, payload_time=0.0)
    got = plants.model_at(baxter, v, 0.0).body_inertia[baxter.payload_body]
    np.testing.assert_allclose(np.asarray(got), sphere.body_inertia[1], rtol=1e-5)
    assert float(plants.reset(baxter).time(baxter)) == 0.0


def test_a_model_without_a_payload_body_keeps_its_masses(tmp_path):
    from models import TWO_LINK

    path = tmp_path / "bare.xml"
    path.write_text(TWO_LINK.replace('<body name="payload" pos="0 0 -0.3"/>', ""))
    plant = plants.load_plant(path)
    assert plant.payload_body == -1
    m = plants.model_at(plant, plants.nominal(plant), 1.0)
    np.testing.assert_array_equal(np.asarray(m.body_mass), np.asarray(plant.model.body_mass))
    np.testing.assert_array_equal(np.asarray(m.body_inertia), np.asarray(plant.model.body_inertia))


@pytest.mark.parametrize("payload_kg", [0.0, 0.6])
def test_static_bodies_are_fused_the_payload_kept_and_the_dynamics_unchanged(payload_kg):
    """``load_mjmodel`` merges bodies without joints into their parents but keeps the
    payload body: against MuJoCo C on the file as written, the same accelerations, bias
    forces and payload position (float64) at a random state, with and without a payload."""
    import mujoco

    path = plants.asset_path("baxter_left_arm.xml")
    raw, fused = mujoco.MjModel.from_xml_path(str(path)), plants.load_mjmodel(path)
    assert (raw.nbody, fused.nbody) == (24, 9) and (raw.nv, raw.nu) == (fused.nv, fused.nu)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload") for m in (raw, fused)]
    assert fused.body(int(fused.body_parentid[ids[1]])).name == "left_wrist"
    rng = np.random.default_rng(7)
    q, qd, u = rng.uniform(-0.8, 0.8, (3, raw.nq))
    out = []
    for m, pid in zip((raw, fused), ids, strict=True):
        m.body_mass[pid] = payload_kg
        m.body_inertia[pid] = 0.4 * payload_kg * 0.03**2
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, qd, u
        mujoco.mj_forward(m, d)
        out.append((d.qacc.copy(), d.qfrc_bias.copy(), d.xpos[pid].copy()))
    for a, b in zip(*out, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9)


def test_sensor_noise(baxter):
    v = plants.nominal(baxter, noise_std_q=0.01, noise_std_qd=0.1)
    s = plants.reset(baxter)
    keys = jax.random.split(jax.random.PRNGKey(0), 2000)
    meas = jax.vmap(lambda k: plants.observe(baxter, v, s, k))(keys)
    assert abs(float(jnp.std(meas.q)) - 0.01) < 1e-3
    assert abs(float(jnp.std(meas.qd)) - 0.1) < 1e-2
    clean = plants.observe(baxter, plants.nominal(baxter), s, keys[0])
    assert float(jnp.abs(clean.q).max()) == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"payload_mass": -0.5}, "payload_mass must be >= 0"),
        ({"payload_mass": [0.5, 1.0], "payload_time": [1.0]}, "of the same length"),
        ({"payload_mass": [0.5, 1.0], "payload_time": [2.0, 1.0]}, "strictly increasing"),
        ({"payload_mass": [0.5, -1.0], "payload_time": [1.0, 2.0]}, "payload_mass must be >= 0"),
        ({"stiffness_scale": -1.0}, "stiffness_scale must be finite and > 0"),
        ({"stiffness_scale": np.ones(3)}, r"stiffness_scale must be a scalar or have shape \(7,\)"),
        ({"noise_std_q": -1}, "noise_std_q must be >= 0"),
    ],
)
def test_bad_variation_is_rejected(baxter, kwargs, match):
    with pytest.raises(ValueError, match=match):
        plants.nominal(baxter, **kwargs)


def test_bad_friction_is_rejected():
    with pytest.raises(ValueError, match="friction viscous must be >= 0"):
        plants.viscous_coulomb(7, viscous=-1.0)
    with pytest.raises(ValueError, match="static .* must be >= coulomb"):
        plants.stribeck(7, coulomb=0.5, static=0.1)


def test_command_of_wrong_length_is_rejected(baxter):
    v, s = plants.nominal(baxter), plants.reset(baxter)
    with pytest.raises(ValueError, match=r"theta_m must have shape \(7,\)"):
        plants.step(baxter, v, s, jnp.zeros(6))
    with pytest.raises(ValueError, match=r"theta_m_seq must have shape \(T, 7\)"):
        plants.rollout(baxter, v, s, jnp.zeros((5, 3)))


def test_a_batch_steps_without_limit_rows_only_where_no_rollout_is_at_a_limit(
    baxter, baxter_batches
):
    """Inside ``vmap_rollouts`` a tick in which no rollout starts a substep at a joint
    limit is stepped without the limit rows (MuJoCo C builds a limit row only where it
    is active): every rollout matches MuJoCo C as closely as MJX's every-row step does,
    in a batch of three that never reaches a limit and in one whose third rollout drives
    joint e1 into its lower limit (both batches of the same size: one program each)."""
    from nacjax.plants import idle_limits

    assert idle_limits._without_limits(baxter.model) is not None  # this MJX can skip them
    plain, skipping = baxter_batches
    n_ticks = 150  # baxter_case's horizon: the programs of baxter_batches
    ranges = np.asarray(baxter.joint_range)
    inside = [
        sinusoid_commands(7, n_ticks, baxter.control_dt, amplitude=0.2, seed=s, ranges=ranges)
        for s in (4, 5, 6)
    ]
    e1 = baxter.joint_names.index("left_e1")
    pushed = inside[1].copy()
    pushed[:, e1] = ranges[e1, 0] - 0.3 * np.sin(np.linspace(0, np.pi, n_ticks))
    vs = plants.stack([plants.nominal(baxter)] * 3)
    for batch in (inside, [*inside[:2], pushed]):
        cmds = jnp.asarray(np.stack(batch), jnp.float32)
        states = _stacked([plants.reset(baxter, c[0]) for c in batch])
        (_, meas), (_, full) = skipping(vs, states, cmds), plain(vs, states, cmds)
        np.testing.assert_allclose(np.asarray(meas.q), np.asarray(full.q), atol=1e-6)
        for i, cmd in enumerate(batch):
            q_ref, qd_ref = mujoco_c_rollout(baxter.path, cmd, baxter.n_substeps, qpos0=cmd[0])
            # at an active limit MJX's float32 solver and MuJoCo C's float64 one differ
            # more than free motion does (measured 1.7e-4 rad on e1 with every row built)
            q_tol = Q_TOL if cmd is not pushed else 1e-3
            assert np.abs(np.asarray(meas.q[i]) - q_ref).max() < q_tol
            if cmd is not pushed:
                assert np.abs(np.asarray(meas.qd[i]) - qd_ref).max() < QD_TOL
    # e1 reached its (soft) limit in the pushed rollout and was held far above where
    # its spring pulled it; no joint of the others came near a limit
    assert ranges[e1, 0] > q_ref[:, e1].min() > pushed[:, e1].min() + 0.2
    for cmd in inside:
        assert np.min(np.minimum(cmd - ranges[:, 0], ranges[:, 1] - cmd)) > 0.05
