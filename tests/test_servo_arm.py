"""An arm under joint position servos as users' arms are: the file as published loads
with one line per change MJX needs; the servo's K_d and torque limits are read; the
plant's steps against MuJoCo C's own; the exact model with K_d against MuJoCo C's inverse
dynamics; the torque-limit count against MuJoCo C's actuator forces."""

from __future__ import annotations

import types
import warnings

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from models import SERVO_GRIPPER

import nacjax
from nacjax import networks, plants
from nacjax.experiments import rollouts


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("servo") / "arm.xml"
    path.write_text(SERVO_GRIPPER)
    return path


@pytest.fixture(scope="module")
def plant(arm_file):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", plants.ModelAdjusted)
        return plants.load_plant(arm_file)


def _held_arm(path):
    """MuJoCo C's model of the same arm, adjusted by hand as the messages say: the
    finger's joint and its tendon actuator removed, ``implicitfast``."""
    spec = mujoco.MjSpec.from_file(str(path))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.delete(spec.actuator("grip"))
    spec.delete(spec.tendon("grip"))
    spec.delete(spec.joint("finger"))
    spec.delete(spec.key("home"))
    return spec.compile()


def test_a_published_servo_arm_loads_with_one_line_per_change(tmp_path):
    arm_file = tmp_path / "published.xml"  # a file no other test loaded (said once)
    arm_file.write_text(SERVO_GRIPPER)
    with pytest.warns(plants.ModelAdjusted) as caught:
        p = plants.load_plant(arm_file)
    said = " / ".join(str(w.message) for w in caught)
    assert "'implicitfast'" in said and "'grip' drives a tendon" in said and "'finger'" in said
    assert p.kind == "servo" and p.joint_names == ("j1", "j2")
    np.testing.assert_allclose(p.stiffness, [400, 300])
    np.testing.assert_allclose(p.servo_damping, [40, 30])
    np.testing.assert_allclose(p.torque_range, [[-15, 15], [-6, 6]])
    assert plants.pendulum().kind == "elastic"


@pytest.mark.parametrize("physics", ["c", "mjx"])
def test_the_plant_steps_as_mujoco_c_with_the_servo_damping_and_torque_limits(
    plant, arm_file, physics
):
    """Commands far enough from the state that both servos saturate on some ticks. MJX's
    implicitfast keeps a clamped actuator's damping in its implicit step, where MuJoCo C
    (since 3.5) drops it (docs/traps.md): on MJX the limits are checked off."""
    if physics == "mjx":
        arm_file = arm_file.with_name("unlimited.xml")
        text = SERVO_GRIPPER.replace(' forcerange="-15 15"', "").replace(' forcerange="-6 6"', "")
        arm_file.write_text(text)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", plants.ModelAdjusted)
            plant = plants.load_plant(arm_file)
    m = _held_arm(arm_file)
    p = plants.with_physics(plant, physics)
    d = mujoco.MjData(m)
    var = plants.nominal(p)
    state = plants.reset(p, jnp.zeros(2))
    step = nacjax.jit(lambda s, u: plants.step(p, var, s, u))
    limited = 0
    for k in range(40):
        u = np.array([0.6 * np.sin(0.3 * k), -0.8 * np.cos(0.2 * k)])
        for _ in range(p.n_substeps):
            d.ctrl[:] = u
            mujoco.mj_step(m, d)
            limited += int(np.any(np.abs(d.actuator_force) >= [15, 6]))
        state = step(state, jnp.asarray(u, jnp.float32))
    assert limited > 0  # the forces reach the limits (on MJX: would have)
    obs = plants.observe(p, var, state, jax.random.PRNGKey(0))
    np.testing.assert_allclose(obs.q, d.qpos, atol=2e-4)
    np.testing.assert_allclose(obs.qd, d.qvel, atol=5e-3)


def _check_exact_command(plant, m, seed):
    """nacjax's exact command against ``u = θ + (τ + K_d θ̇₁) / K_p``, ``τ`` the servo's
    share of MuJoCo C's ``mj_inverse`` (less the gravity compensation its actuators
    add), in float64, at three random states."""
    d = mujoco.MjData(m)
    net, params = networks.exact_model(plant)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, qd1, qd2, qdd = rng.uniform(-1, 1, 2), *rng.normal(0, 1.0, (3, 2))
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd1, qdd
        mujoco.mj_inverse(m, d)
        servo = d.qfrc_inverse - d.qfrc_gravcomp * m.jnt_actgravcomp
        want = q + (servo + np.array([40.0, 30.0]) * qd1) / np.array([400.0, 300.0])
        got = net.apply(params, *(jnp.asarray(x, jnp.float32) for x in (qd1, q, qd2, qdd)))
        np.testing.assert_allclose(np.asarray(got) - q, want - q, atol=1e-5, rtol=1e-4)


def test_the_exact_command_accounts_for_the_servo_damping(plant, arm_file):
    """``u = θ + (τ + K_d θ̇₁) / K_p`` with ``τ`` MuJoCo C's ``mj_inverse`` (inertia,
    Coriolis, gravity, the joints' damping), in float64."""
    _check_exact_command(plant, _held_arm(arm_file), seed=3)


def test_torque_limit_hits_are_counted_where_mujoco_c_clips_the_force(plant, arm_file):
    m = _held_arm(arm_file)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-1, 1, (50, 2)), rng.normal(0, 1, (50, 2))
    u = q + rng.normal(0, 0.03, (50, 2))
    hit = np.zeros((50, 2), bool)
    for k in range(50):
        d.qpos[:], d.qvel[:], d.ctrl[:] = q[k], qd[k], u[k]
        mujoco.mj_forward(m, d)
        hit[k] = np.isclose(np.abs(d.actuator_force), [15.0, 6.0])
    logs = types.SimpleNamespace(q=q[None], qd=qd[None], theta_m=u[None])
    frac = rollouts.torque_limited_fraction(logs, plant)
    assert 0 < hit.mean() < 1
    np.testing.assert_allclose(frac[0], hit.mean(0))
    assert rollouts.torque_limited_fraction(logs, plants.pendulum()) is None


def test_the_exact_command_accounts_for_gravity_compensation_and_joint_springs(tmp_path):
    """Body ``gravcomp`` (on the passive side, and routed through j2's actuator with
    ``actuatorgravcomp``) and a joint spring lower what the servo must supply: against
    MuJoCo C's ``mj_inverse`` less the compensation its actuator adds."""
    text = (
        SERVO_GRIPPER.replace('<body name="l1">', '<body name="l1" gravcomp="1">')
        .replace(
            '<body name="l2" pos="0 0 -0.3">', '<body name="l2" pos="0 0 -0.3" gravcomp="0.5">'
        )
        .replace('range="-1.5 1.5" damping="0.2"', 'range="-1.5 1.5" damping="0.2" stiffness="5"')
        .replace('range="-2 2" damping="0.1"', 'range="-2 2" damping="0.1" actuatorgravcomp="true"')
    )
    path = tmp_path / "gravcomp.xml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", plants.ModelAdjusted)
        plant = plants.load_plant(path)
    m = _held_arm(path)
    assert m.body_gravcomp.max() == 1.0 and m.jnt_actgravcomp[1] == 1
    _check_exact_command(plant, m, seed=5)
