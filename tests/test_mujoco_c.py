"""The MuJoCo C physics path (``physics='c'``) against MuJoCo C stepped here by hand.

The reference is a plain ``mj_step`` loop on the model file, with the variation's
fields (spring stiffness, payload, friction torque from each substep's velocity)
written in by this test as the plant's docs define them; the path under test runs
inside a jitted, vmapped scan and hands its substeps to the compiled tick
(:mod:`nacjax.plants.mj_tick`), or with ``NACJAX_C_TICK=python`` to a host call
(``mj_step`` for one rollout, ``mujoco.rollout`` for a batch).
"""

import shutil
import warnings

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import nacjax
from nacjax import plants
from nacjax.experiments import ConfigError, get_config
from nacjax.plants import mj_tick
from nacjax.tuning import differentiable

TICKS = 25


def _reference(plant, commands, scale, payload):
    """``(q, qd)`` after each tick from rest at the first command: ``mj_step`` on the
    file, the fields written by hand; ``payload``: ``(mass, time)``."""
    m = plants.load_mjmodel(plant.path, keep=plant.payload_name)
    d = mujoco.MjData(m)
    d.qpos[:] = commands[0]
    kp = m.actuator_gainprm[:, 0] * np.asarray(scale, np.float64)
    m.actuator_gainprm[:, 0], m.actuator_biasprm[:, 1] = kp, -kp
    body = plant.payload_body
    qs, qds = [], []
    for k, u in enumerate(np.asarray(commands, np.float64)):
        t = k * plant.control_dt
        if body >= 0:
            mass = payload[0] if t >= payload[1] - 1e-12 else 0.0
            m.body_mass[body] = mass
            m.body_inertia[body] = 0.4 * mass * float(plant.payload_radius) ** 2
        d.ctrl[:] = u
        for _ in range(plant.n_substeps):
            mujoco.mj_step(m, d)
        qs.append(d.qpos.copy())
        qds.append(d.qvel.copy())
    return np.array(qs), np.array(qds)


def _commands(plant, seed, amplitude=0.3):
    rng = np.random.default_rng(seed)
    n = plant.n_joints
    t = np.arange(TICKS)[:, None] * plant.control_dt
    w = rng.uniform(2, 6, n)
    return (amplitude * np.sin(w * t + rng.uniform(0, 1, n))).astype(np.float32)


@pytest.fixture(scope="module")
def baxter_c():
    return plants.with_physics(plants.baxter(), "c")


def _batched_rollout(plant):
    def one(v, q0, u):
        return plants.rollout(plant, v, plants.reset(plant, q0), u)[1]

    return nacjax.jit(jax.vmap(one))


def test_baxter_batch_matches_mj_step_with_springs_and_payload(baxter_c):
    plant = baxter_c
    scales = [np.ones(7), np.linspace(0.7, 1.3, 7), np.full(7, 1.1)]
    payloads = [(0.0, 0.0), (2.0, 0.1), (1.0, 0.0)]  # the second attaches mid-run
    variations = [
        plants.nominal(plant, payload_mass=p[0], payload_time=p[1], stiffness_scale=s)
        for s, p in zip(scales, payloads, strict=True)
    ]
    commands = np.stack([_commands(plant, i) for i in range(3)])
    q0 = commands[:, 0]
    seen = _batched_rollout(plant)(plants.stack(variations), jnp.asarray(q0), commands)
    for i in range(3):
        q, qd = _reference(plant, commands[i], scales[i], payloads[i])
        np.testing.assert_allclose(np.asarray(seen.q[i]), q, atol=2e-6)
        np.testing.assert_allclose(np.asarray(seen.qd[i]), qd, atol=2e-5)
    assert np.abs(np.asarray(seen.q[1]) - np.asarray(seen.q[2])).max() > 1e-3  # fields differ


def test_a_single_rollout_and_a_nested_batch_step_the_same(pendulum):
    """One rollout (``mj_step`` in the callback) and a ``(2, 2)`` batch of vmapped
    vmaps (``mujoco.rollout``, one call per substep under friction) against the
    reference, with Stribeck friction that switches on part-way."""
    plant = plants.with_physics(pendulum, "c")
    fric = plants.stribeck(1, viscous=0.05, coulomb=0.2, static=0.3, stribeck_velocity=0.2)
    var = plants.nominal(plant, friction_after=fric, friction_switch_time=0.1)
    u = _commands(plant, 7, amplitude=1.0)

    def run(v, u):
        return plants.rollout(plant, v, plants.reset(plant, u[0]), u)[1]

    one = nacjax.jit(run)(var, u)
    q_ref, qd_ref = _reference_switching(plant, u, fric, switch=0.1)
    np.testing.assert_allclose(np.asarray(one.q), q_ref, atol=2e-6)
    np.testing.assert_allclose(np.asarray(one.qd), qd_ref, atol=2e-5)

    nested = nacjax.jit(jax.vmap(jax.vmap(run, in_axes=(None, 0)), in_axes=(None, 0)))
    us = np.stack([np.stack([u, 0.5 * u]), np.stack([-u, u])])
    many = nested(var, us)
    assert many.q.shape == (2, 2, TICKS, 1)
    np.testing.assert_allclose(np.asarray(many.q[0, 0]), np.asarray(one.q), atol=1e-7)
    q_half, _ = _reference_switching(plant, 0.5 * u, fric, switch=0.1)
    np.testing.assert_allclose(np.asarray(many.q[0, 1]), q_half, atol=2e-6)


def _reference_switching(plant, u, fric, switch):
    """The reference with no friction before ``switch`` and ``fric`` from the first
    tick that starts at or after it."""
    k = int(np.ceil(switch / plant.control_dt - 1e-9))
    leaves = [np.asarray(x) for x in (fric.viscous, fric.coulomb, fric.static)] + [
        np.asarray(fric.stribeck_velocity),
        np.asarray(fric.smoothing_velocity),
    ]
    zero = [np.zeros(1), np.zeros(1), np.zeros(1), leaves[3], leaves[4]]
    m = plants.load_mjmodel(plant.path)
    d = mujoco.MjData(m)
    d.qpos[:] = u[0]
    qs, qds = [], []
    for i, cmd in enumerate(np.asarray(u, np.float64)):
        b, fc, fs, vs, ve = leaves if i >= k else zero
        d.ctrl[:] = cmd
        for _ in range(plant.n_substeps):
            v = d.qvel
            level = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
            d.qfrc_applied[:] = -(b * v + level * np.tanh(v / ve))
            mujoco.mj_step(m, d)
        qs.append(d.qpos.copy())
        qds.append(d.qvel.copy())
    return np.array(qs), np.array(qds)


def test_mass_matrix_is_mujocos_with_the_payload(baxter_c):
    plant = baxter_c
    var = plants.nominal(plant, payload_mass=1.5, payload_time=0.0)
    q0 = jnp.asarray(np.linspace(-0.4, 0.4, 7), jnp.float32)
    state = plants.reset(plant, q0)
    M = np.asarray(nacjax.jit(lambda s: plants.mass_matrix(plant, var, s))(state))
    m = plants.load_mjmodel(plant.path)
    m.body_mass[plant.payload_body] = 1.5
    m.body_inertia[plant.payload_body] = 0.4 * 1.5 * float(plant.payload_radius) ** 2
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(q0, np.float64)
    mujoco.mj_forward(m, d)
    ref = np.zeros((7, 7))
    mujoco.mj_fullM(m, d, ref)
    np.testing.assert_allclose(M, ref, rtol=1e-5, atol=1e-6)


def test_the_c_path_refuses_gradients_and_a_drive_without_the_compiled_tick(monkeypatch):
    monkeypatch.setenv("NACJAX_C_TICK", "python")
    with pytest.raises(ValueError, match="drive only in the compiled"):
        plants.with_physics(plants.baxter(drive="rethink"), "c")
    with pytest.raises(ConfigError, match="run.physics"):
        get_config("baxter-exp1", {"run.physics": "c"}).make_plant()
    assert get_config("baxter-exp1").make_plant().physics == "mjx"  # auto, no compiled tick
    monkeypatch.delenv("NACJAX_C_TICK")
    with pytest.raises(ValueError, match="physics must be one of"):
        plants.with_physics(plants.pendulum(), "bullet")
    with pytest.raises(ConfigError, match="run.physics must be one of"):
        get_config("pendulum-friction", {"run.physics": "C"})
    with pytest.raises(ConfigError, match="gradients"):
        differentiable(get_config("pendulum-friction", {"run.physics": "c"}))
    c = plants.with_physics(plants.pendulum(), "c")
    var = plants.nominal(c)

    def final_q(u):
        return plants.rollout(c, var, plants.reset(c, u[0]), u)[0].data.qpos

    with pytest.raises(ValueError, match="no derivatives"):
        jax.jvp(final_q, (jnp.zeros((3, 1)),), (jnp.ones((3, 1)),))
    # auto: MuJoCo C on this CPU, the drive in the compiled tick (MJX without it, above)
    assert get_config("pendulum-friction").make_plant().physics == "c"
    assert get_config("baxter-exp1").make_plant().physics == "c"
    assert differentiable(get_config("pendulum-friction")).make_plant().physics == "mjx"


def test_a_payload_body_named_otherwise_is_kept_and_carries_the_payload(tmp_path):
    """``load_plant(path, payload_body=NAME)`` keeps that body out of the fusion of
    static bodies, and both physics paths put the payload's mass on it."""
    spec = mujoco.MjSpec.from_file(str(plants.asset_path("baxter_left_arm.xml")))
    spec.body("payload").name = "tool_mass"
    path = tmp_path / "baxter_renamed.xml"
    path.write_text(spec.to_xml())
    plant = plants.with_physics(plants.load_plant(path, payload_body="tool_mass"), "c")
    m = plants.load_mjmodel(path, keep="tool_mass")
    assert plant.payload_body == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool_mass") > 0
    commands = _commands(plant, 3)
    seen = _batched_rollout(plant)(
        plants.stack([plants.nominal(plant, payload_mass=2.0)]),
        jnp.asarray(commands[:1]),
        commands[None],
    )
    q, _ = _reference(plant, commands, np.ones(7), (2.0, 0.0))
    np.testing.assert_allclose(np.asarray(seen.q[0]), q, atol=2e-6)
    q_free, _ = _reference(plant, commands, np.ones(7), (0.0, 0.0))
    assert np.abs(q - q_free).max() > 1e-3  # the payload acts


def test_without_the_callback_emitter_the_path_falls_back_to_pure_callback(monkeypatch):
    """A JAX without the internals ``host_call`` lowers through gets ``pure_callback``:
    the same steps (a nested batch included)."""
    from nacjax import _host

    monkeypatch.setenv("NACJAX_C_TICK", "python")
    plant = plants.with_physics(plants.pendulum(), "c")
    var = plants.nominal(plant)
    u = jnp.asarray(_commands(plant, 5, amplitude=1.0))

    def run(u):
        return plants.rollout(plant, var, plants.reset(plant, u[0]), u)[1].q

    fast = jax.jit(jax.vmap(run))(jnp.stack([u, -u]))
    monkeypatch.setattr(_host, "_emit", None)
    traced = []
    pure = jax.pure_callback
    monkeypatch.setattr(jax, "pure_callback", lambda *a, **k: traced.append(1) or pure(*a, **k))
    slow = jax.jit(jax.vmap(run))(jnp.stack([u, -u]))
    assert traced  # the fallback was taken
    np.testing.assert_array_equal(np.asarray(fast), np.asarray(slow))


@pytest.mark.skipif(
    not (shutil.which("c++") or shutil.which("g++")), reason="no C++ compiler to build the tick"
)
def test_the_compiled_tick_steps_as_the_host_call_bit_for_bit(monkeypatch):
    """The compiled handler against the host call it replaces, on Baxter: a batch of
    three (a payload attached mid-run, Stribeck friction switching on, stiffness
    scales) and a single rollout. The program holds the handler's call (no call back
    into Python), and the host call's program does not."""
    assert mj_tick.library() is not None
    plant = plants.with_physics(plants.baxter(), "c")
    fric = plants.stribeck(7, viscous=0.05, coulomb=0.2, static=0.3, stribeck_velocity=0.2)
    variations = [
        plants.nominal(plant, payload_mass=2.0, payload_time=0.02),
        plants.nominal(plant, friction_after=fric, friction_switch_time=0.02),
        plants.nominal(plant, stiffness_scale=np.linspace(0.7, 1.3, 7)),
    ]
    commands = np.stack([_commands(plant, i) for i in range(3)])
    args = (plants.stack(variations), jnp.asarray(commands[:, 0]), commands)

    def bits(v, q0, u):
        return plants.rollout(plant, v, plants.reset(plant, q0), u)[0].data.bits

    def run(how):
        monkeypatch.setenv("NACJAX_C_TICK", how)
        batched, one = jax.jit(jax.vmap(bits)), jax.jit(bits)
        one_args = jax.tree_util.tree_map(lambda x: x[0], args)
        text = batched.lower(*args).as_text()
        return np.asarray(batched(*args)), np.asarray(one(*one_args)), text

    ffi_batch, ffi_one, ffi_text = run("ffi")
    host_batch, host_one, host_text = run("python")
    assert mj_tick.TARGET in ffi_text and mj_tick.TARGET not in host_text
    # without friction every bit; with it the last bits of float64, where the C
    # library's exp and tanh differ from NumPy's
    np.testing.assert_array_equal(ffi_batch[[0, 2]], host_batch[[0, 2]])
    np.testing.assert_allclose(
        ffi_batch[1].view(np.float64), host_batch[1].view(np.float64), rtol=1e-13, atol=1e-15
    )
    np.testing.assert_array_equal(ffi_one, host_one)
    np.testing.assert_array_equal(ffi_one, ffi_batch[0])
    assert len({row.tobytes() for row in ffi_batch}) == 3  # the variations act


def test_a_tick_that_cannot_be_built_warns_once_and_keeps_the_host_call(monkeypatch, tmp_path):
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("NACJAX_CACHE", str(tmp_path / "cache"))
    mj_tick.library.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="calls back into Python"):
            assert mj_tick.library() is None
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert not mj_tick.available()  # decided once: no second warning
    finally:
        mj_tick.library.cache_clear()


def test_a_new_build_replaces_the_older_ones_in_the_cache(monkeypatch, tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    stale = cache / "mj_tick-0000000000000000.so"
    stale.write_bytes(b"an older build")
    other = cache / "unrelated.txt"
    other.write_text("kept")
    monkeypatch.setenv("NACJAX_CACHE", str(cache))
    mj_tick.library.cache_clear()
    try:
        assert mj_tick.library() is not None
    finally:
        mj_tick.library.cache_clear()
    assert not stale.exists() and other.exists()
    assert len(list(cache.glob("mj_tick-*.so"))) == 1
