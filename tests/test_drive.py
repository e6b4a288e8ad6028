"""The drive between a position command and the spring, against MuJoCo C stepping the
same MJCF with the drive written out again in NumPy (rate limit, latency, servo
with integral action, bias feedforward, damping across the spring, joint losses)."""

import copy
import math

import mujoco
import numpy as np
import pytest
from reference import sinusoid_commands

import nacjax
from nacjax import plants

DRIVE = dict(
    rate_limit=1.5,
    latency_steps=3,
    servo_tau=0.02,
    servo_ki=2.0,
    gravity_ff=1.0,
    spring_damping=0.3,
    viscous=0.1,
    coulomb=0.05,
)


def _drive_c(path, commands, n_substeps, q0, p, stiffness_scale, payload=None):
    """MuJoCo C with the drive in NumPy and each spring scaled; q after each tick (float64).

    ``payload``: ``(mass, radius, known)``, a solid sphere on the body ``payload`` from
    the start; unless ``known``, the drive's feedforward takes the bias force of a
    second model, the arm as the file has it, at the state each step starts from.
    """
    m = mujoco.MjModel.from_xml_path(str(path))
    m.actuator_gainprm[:, 0] *= stiffness_scale
    m.actuator_biasprm[:, 1] *= stiffness_scale
    arm, d_arm = m, None
    if payload is not None:
        arm = copy.copy(m)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        m.body_mass[body] = payload[0]
        m.body_inertia[body] = 0.4 * payload[0] * payload[1] ** 2
        d_arm = None if payload[2] else mujoco.MjData(arm)
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.ctrl[:] = q0
    mujoco.mj_forward(arm, d)  # the bias at reset: the arm's
    bias = d.qfrc_bias.copy()
    dt = m.opt.timestep
    K = m.actuator_gainprm[:, 0].copy()
    setpoint, integral, motor, previous = q0.copy(), np.zeros_like(q0), q0.copy(), q0.copy()
    out = []
    for u_tick in commands:
        for j in range(n_substeps):
            u = previous if j < p["latency_steps"] else u_tick
            step = p["rate_limit"] * dt
            setpoint = setpoint + np.clip(u - setpoint, -step, step)
            integral = integral + p["servo_ki"] * dt * (setpoint - d.qpos)
            target = setpoint + integral + p["gravity_ff"] * bias / K
            new_motor = motor + (1 - math.exp(-dt / p["servo_tau"])) * (target - motor)
            across = p["spring_damping"] * ((new_motor - motor) / dt - d.qvel)
            losses = -(p["viscous"] * d.qvel + p["coulomb"] * np.tanh(d.qvel / 0.05))
            motor = new_motor
            d.ctrl[:] = motor
            d.qfrc_applied[:] = across + losses
            if d_arm is not None:  # the arm's bias at the state this step starts from
                d_arm.qpos[:], d_arm.qvel[:] = d.qpos, d.qvel
                mujoco.mj_forward(arm, d_arm)
            mujoco.mj_step(m, d)
            bias = (d if d_arm is None else d_arm).qfrc_bias.copy()
        previous = u_tick.copy()
        out.append(d.qpos.copy())
    return np.array(out)


# each plant's rollouts are as long as in tests/test_plant_mjx.py, so that each plant
# and physics is one compiled program per variation structure, shared by the tests here
# and (through the run's compilation cache) the drive-less rollout with that file's
T = {"pendulum": 200, "baxter": 150}


@pytest.fixture(scope="module")
def c_rollouts():
    """The compiled MuJoCo C tick's rollout of each plant, made once for the file."""
    made = {}

    def get(plant):
        if plant.path not in made:
            c = plants.with_physics(plant, "c")
            made[plant.path] = c, nacjax.jit(lambda v, s, u: plants.rollout(c, v, s, u))
        return made[plant.path]

    return get


@pytest.mark.parametrize("physics", ["mjx", "c"])
@pytest.mark.parametrize("which", ["pendulum", "baxter"])
def test_drive_matches_mujoco_c_with_the_drive_in_numpy(which, physics, request, c_rollouts):
    """Both physics paths: MJX (float32, to 2e-4 rad) and the compiled MuJoCo C tick
    (float64 physics, the drive's state rounded to float32 between ticks: 1e-5 rad)."""
    plant = request.getfixturevalue(which)
    if physics == "mjx":
        rollout, tol = request.getfixturevalue(f"{which}_rollout"), 2e-4
    else:
        plant, rollout = c_rollouts(plant)
        tol = 1e-5
    n = plant.n_joints
    cmds = sinusoid_commands(
        n, T[which], plant.control_dt, amplitude=0.4, seed=3, ranges=np.asarray(plant.joint_range)
    ).astype(np.float32)
    # springs off their model value, so the feed-forward's K is the scaled one
    scale = np.linspace(0.7, 1.3, n).astype(np.float32) if n > 1 else np.float32(0.7)
    var = plants.nominal(plant, drive=plants.drive(n, **DRIVE), stiffness_scale=scale)
    state = plants.reset(plant, cmds[0])
    _, meas = rollout(var, state, cmds)
    c_args = (plant.n_substeps, cmds[0].astype(np.float64), DRIVE, scale.astype(np.float64))
    ref = _drive_c(plant.path, cmds.astype(np.float64), *c_args)
    np.testing.assert_allclose(np.asarray(meas.q), ref, atol=tol)
    # the drive matters: the same commands without it end elsewhere; a drive with
    # every stage off is eq. 1 to float32 rounding
    _, plain = rollout(plants.nominal(plant), state, cmds)
    assert np.abs(np.asarray(plain.q) - ref).max() > 10 * 2e-4
    _, off = rollout(plants.nominal(plant, drive=plants.ideal_drive(n)), state, cmds)
    np.testing.assert_allclose(np.asarray(off.q), np.asarray(plain.q), atol=1e-5)


@pytest.mark.parametrize("physics", ["mjx", "c"])
def test_the_drives_feedforward_leaves_the_payload_out(physics, baxter, baxter_rollout, c_rollouts):
    """A payload from the start: the drive's gravity feedforward is the arm's without
    it (a second MuJoCo C model, the file's), so the payload's weight sags the arm."""
    plant, rollout, tol = baxter, baxter_rollout, 2e-4
    if physics == "c":
        (plant, rollout), tol = c_rollouts(baxter), 1e-5
    n, mass = plant.n_joints, 2.5
    cmds = sinusoid_commands(
        n,
        T["baxter"],
        plant.control_dt,
        amplitude=0.4,
        seed=4,
        ranges=np.asarray(plant.joint_range),
    ).astype(np.float32)
    p = dict(DRIVE, latency_steps=0, rate_limit=np.inf)
    var = plants.nominal(plant, drive=plants.drive(n, **p), payload_mass=mass, payload_time=0.0)
    state = plants.reset(plant, cmds[0])
    _, meas = rollout(var, state, cmds)
    one = np.ones(n)
    args = (plant.n_substeps, cmds[0].astype(np.float64), p, one)
    radius = float(plant.payload_radius)
    ref = _drive_c(plant.path, cmds.astype(np.float64), *args, payload=(mass, radius, False))
    np.testing.assert_allclose(np.asarray(meas.q), ref, atol=tol)
    # a drive that knew the payload would have held the arm elsewhere
    knows = _drive_c(plant.path, cmds.astype(np.float64), *args, payload=(mass, radius, True))
    assert np.abs(knows - ref).max() > 10 * tol


def test_drive_parameters_are_checked(pendulum):
    with pytest.raises(ValueError, match="servo_tau must be finite and >= 0"):
        plants.drive(1, servo_tau=-0.01)
    with pytest.raises(ValueError, match="latency_steps must be an integer >= 0"):
        plants.drive(1, latency_steps=1.5)
    with pytest.raises(ValueError, match=r"rate_limit must be a scalar or have shape \(1,\)"):
        plants.drive(1, rate_limit=[1.0, 2.0])
    with pytest.raises(ValueError, match="latency_steps must be in 0..20"):
        plants.nominal(pendulum, drive=plants.drive(1, latency_steps=21))


@pytest.mark.parametrize("name", sorted(plants.BAXTER_DRIVES))
def test_calibrated_baxter_drives_load(baxter, name):
    d = plants.drive_as_dict(plants.baxter(drive=name).drive)
    assert len(d["servo_tau"]) == 7 and min(d["servo_tau"]) > 0
    assert d["gravity_ff"] == 1.0
    assert baxter.drive is None  # the ideal plant: eq. 1
    with pytest.raises(plants.ModelError, match="drive must be"):
        plants.baxter(drive="fast")


@pytest.mark.parametrize("name", sorted(plants.BAXTER_DRIVES))
def test_calibrated_damping_is_stable_on_the_physics_step(baxter, name):
    """Damping across the spring and the drive's viscous friction are explicit torques
    on each physics step; explicit Euler on ``M v̇ = −(C + D) v`` is stable only while
    ``dt λ_max(M⁻¹ (C + D)) < 2``. Checked with MuJoCo C's mass matrix at random poses
    (the calibration keeps a margin; this is the bound itself)."""
    d = plants.drive_as_dict(plants.baxter(drive=name).drive)
    c = np.asarray(d["spring_damping"]) + np.asarray(d["viscous"])
    m = mujoco.MjModel.from_xml_path(baxter.path)
    data = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    jr = m.jnt_range[:7]
    worst = 0.0
    for _ in range(300):
        data.qpos[:7] = rng.uniform(jr[:, 0], jr[:, 1])
        mujoco.mj_forward(m, data)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, data, full)
        h = np.sqrt(c)
        lam = np.linalg.eigvalsh(h[:, None] * np.linalg.inv(full[:7, :7]) * h[None, :]).max()
        worst = max(worst, m.opt.timestep * lam)
    assert worst < 2.0
