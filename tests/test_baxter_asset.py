"""The Baxter asset against the URDF, through an independent rigid-body library.

Pinocchio loads the same URDF (the whole robot, fingers and right arm included);
with every other joint at zero, the left-arm block of its mass matrix and gravity
torques must equal MuJoCo's on the generated MJCF. Both libraries work in float64
on the same numbers, so they agree to rounding (measured ~2e-12); 1e-9 leaves room
for summation order while a 1 g change of any link is ~1e-4 away.
"""

import subprocess
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from nacjax import plants

ROOT = plants.asset_path("baxter_left_arm.xml").parents[1]
URDF = ROOT / "assets" / "baxter" / "baxter.urdf"
MJCF = ROOT / "assets" / "baxter_left_arm.xml"
JOINTS = ["left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"]
TOL = 1e-9


@pytest.fixture(scope="module")
def pin_model():
    model = pin.buildModelFromUrdf(str(URDF))
    idx = [model.joints[model.getJointId(n)].idx_q for n in JOINTS]
    return model, idx


def pin_dynamics(pin_model, q7, payload=0.0):
    model, idx = pin_model
    model = model.copy()
    if payload > 0:
        frame = model.frames[model.getFrameId("left_gripper")]
        r = 0.03
        inertia = pin.Inertia(payload, np.zeros(3), np.eye(3) * 0.4 * payload * r**2)
        model.appendBodyToJoint(frame.parentJoint, inertia, frame.placement)
    data = model.createData()
    q = pin.neutral(model)
    q[idx] = q7
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q)
    return M[np.ix_(idx, idx)], g[idx]


def mujoco_dynamics(m, q7, payload=0.0):
    d = mujoco.MjData(m)
    pid = m.body("payload").id
    m.body_mass[pid] = payload
    m.body_inertia[pid] = 0.4 * payload * 0.03**2
    d.qpos[:] = q7
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias.copy()  # qvel = 0: the bias force is gravity


def _configs(m, n=20, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(m.jnt_range[:, 0], m.jnt_range[:, 1], size=(n, m.nq))


def max_mismatch(m, pin_model, payload=0.0):
    worst = 0.0
    for q in _configs(m):
        Mm, gm = mujoco_dynamics(m, q, payload)
        Mp, gp = pin_dynamics(pin_model, q, payload)
        worst = max(worst, np.abs(Mm - Mp).max(), np.abs(gm - gp).max())
    return worst


def test_structure():
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    assert [m.joint(i).name for i in range(m.njnt)] == JOINTS
    assert m.nu == 7 and m.nq == 7
    kp = m.actuator_gainprm[:, 0]
    np.testing.assert_array_equal(kp, [843, 843, 843, 843, 250, 250, 250])
    assert m.body("payload").mass[0] == 0.0
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert all(m.jnt_limited)


def test_mass_matrix_and_gravity_match_pinocchio(pin_model):
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    assert max_mismatch(m, pin_model) < TOL


def test_payload_gravity_change_matches_pinocchio(pin_model):
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    for q in _configs(m, 10, seed=1):
        _, g0 = mujoco_dynamics(m, q, 0.0)
        _, g1 = mujoco_dynamics(m, q, 1.3)
        _, p0 = pin_dynamics(pin_model, q, 0.0)
        _, p1 = pin_dynamics(pin_model, q, 1.3)
        np.testing.assert_allclose(g1 - g0, p1 - p0, atol=TOL)
        assert np.abs(g1 - g0).max() > 1.0  # 1.3 kg at the gripper is felt


def test_comparison_detects_a_changed_link_mass(pin_model):
    """The check above fails when the model is wrong: 1 % on one link is seen."""
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.body_mass[m.body("left_lower_elbow").id] *= 1.01
    assert max_mismatch(m, pin_model) > 1e3 * TOL


def test_generator_reproduces_committed_asset():
    out = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_baxter_mjcf.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_generator_rejects_urdf_without_left_arm(tmp_path):
    text = URDF.read_text().replace('name="left_w1"', 'name="left_wrist_one"')
    bad = tmp_path / "no_left.urdf"
    bad.write_text(text)
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "make_baxter_mjcf.py"),
            "--urdf",
            str(bad),
            "--out",
            str(tmp_path / "x.xml"),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "has no left arm: missing left_w1" in out.stderr
    assert "Traceback" not in out.stderr


def _response(dt, command, seconds=2.0):
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    out = []
    for k in range(round(seconds / dt)):
        d.ctrl[:] = command(k * dt)
        mujoco.mj_step(m, d)
        if k % round(0.01 / dt) == 0:
            out.append(d.qpos.copy())
    return np.array(out)


def test_timestep_is_stable():
    """At 1 ms the stiffest spring mode (~44 Hz: the wrist spring against the wrist
    and gripper) has omega*dt < 0.5, far inside the stable range (< 2) of the
    semi-implicit integrator; a 0.3 rad step on every joint rings down and settles."""
    m = mujoco.MjModel.from_xml_path(str(MJCF))
    d = mujoco.MjData(m)
    M, worst = np.zeros((7, 7)), 0.0
    K = np.diag(m.actuator_gainprm[:, 0])
    for q in _configs(m, 200, seed=2):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        worst = max(worst, np.sqrt(scipy.linalg.eigvalsh(K, M)).max())
    assert worst * m.opt.timestep < 0.5
    step = _response(m.opt.timestep, lambda t: 0.3 if t >= 0.1 else 0.0, seconds=6.0)
    assert np.all(np.isfinite(step))
    late = step[-100:]  # last second
    assert np.abs(late - late.mean(axis=0)).max() < 0.01  # rung down


def test_timestep_error_is_first_order_and_small():
    """A smooth 0.5 Hz command: the 1 ms trajectory is within 5e-3 rad (measured
    2.0e-3, studies/integration_accuracy/accuracy.py) of a 10x finer step, and halving the step halves the gap."""

    def cmd(t):
        return 0.3 * np.sin(2 * np.pi * 0.5 * t)

    dt = mujoco.MjModel.from_xml_path(str(MJCF)).opt.timestep
    fine = _response(dt / 10, cmd)
    e1 = np.abs(_response(dt, cmd) - fine).max()
    e2 = np.abs(_response(dt / 2, cmd) - fine).max()
    assert e1 < 5e-3
    assert 1.6 < e1 / e2 < 2.6


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "model file not found"),
        ("<mujoco><worldbody>", "cannot load MJCF"),
        (
            "<mujoco><worldbody><body><joint type='hinge'/><geom size='.1' mass='1'/></body></worldbody></mujoco>",
            "no actuators",
        ),
    ],
)
def test_bad_model_path_gives_clear_error(tmp_path, content, match):
    path = tmp_path / "model.xml"
    if content is not None:
        path.write_text(content)
    with pytest.raises(plants.ModelError, match=match):
        plants.load_plant(path)


def test_motor_actuator_is_rejected(tmp_path):
    xml = MJCF.read_text().replace(
        '<position name="left_s0" joint="left_s0" kp="843"/>',
        '<motor name="left_s0" joint="left_s0"/>',
    )
    path = tmp_path / "motor.xml"
    path.write_text(xml)
    with pytest.raises(plants.ModelError, match="left_s0 is not a <position> actuator"):
        plants.load_plant(path)


def test_negative_stiffness_is_rejected(tmp_path):
    xml = MJCF.read_text().replace('kp="843"/>', 'kp="-843"/>', 1)
    path = tmp_path / "neg.xml"
    path.write_text(xml)
    with pytest.raises(plants.ModelError, match="spring must be > 0"):
        plants.load_plant(path)
