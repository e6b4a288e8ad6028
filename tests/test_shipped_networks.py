"""The networks shipped in assets/networks/ load, and the train command reproduces them."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nacjax import checkpoint, networks, plants, training


@pytest.mark.parametrize(
    "name, n, position",
    [
        ("baxter", 7, False),
        ("baxter-position", 7, True),
        ("baxter-rethink", 7, False),
        ("pendulum", 1, False),
        ("servo-arm", 6, True),  # assets/servo_arm.xml, trained as a model of one's own
    ],
)
def test_shipped_network_loads(name, n, position):
    net, params, cfg = checkpoint.shipped(name)
    assert net.config == networks.NetworkConfig(n_joints=n, position_feature=position)
    plant = {"servo-arm": "servo_arm"}.get(name, name.split("-")[0])
    recipe = training.recipe.default_train_config(plant)
    assert cfg["train"]["epochs"] == recipe.epochs
    assert cfg["train"].get("patience", 0) == recipe.patience  # (older files: none, 0)
    x = [jnp.zeros(n)] * 4
    assert np.all(np.isfinite(np.asarray(net.apply(params, *x))))
    report = json.loads(plants.asset_path(f"networks/{name}/report.json").read_text())
    assert max(report["test"]["normalised_error_per_joint"]) < 0.1


def test_train_command_reproduces_the_shipped_pendulum_network(tmp_path):
    """Same command, same seed: the same network (bit-identical on the machine that
    trained it; on another CPU the float32 reductions may round differently, so
    the check is on the predictions)."""
    report = training.train_plant(tmp_path, plant="pendulum", progress=False)
    net, ours, _ = checkpoint.restore(tmp_path / "network")
    _, shipped, _ = checkpoint.shipped("pendulum")
    ds = training.Dataset.load(tmp_path / "dataset.npz")
    x = jnp.asarray(np.stack([ds.qd[0], ds.q[0], ds.qd[0], ds.qdd[0]], axis=1)[::10])
    pred = jax.vmap(lambda xi, p: net.apply(p, *xi), in_axes=(0, None))
    np.testing.assert_allclose(pred(x, ours), pred(x, shipped), atol=2e-3)
    assert report["epochs"] == training.NETWORK_DEFAULTS["pendulum"].epochs


def _inverse_model_targets(t):
    """``θ_m = θ + K⁻¹ τ`` along a smooth sinusoid of every joint, ``τ`` from MuJoCo C's
    ``mj_inverse`` (inertia, Coriolis, gravity, joint damping)."""
    import mujoco

    plant = plants.baxter()
    m = mujoco.MjModel.from_xml_path(plant.path)
    d = mujoco.MjData(m)
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    mid, amp = (lo + hi) / 2, 0.25 * (hi - lo) / 2
    w = 2 * np.pi * np.linspace(0.1, 0.25, m.nq)
    q = mid + amp * np.sin(w * t[:, None])
    qd = amp * w * np.cos(w * t[:, None])
    qdd = -amp * w**2 * np.sin(w * t[:, None])
    out = np.zeros_like(q)
    for i in range(len(t)):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], qd[i], qdd[i]
        mujoco.mj_inverse(m, d)
        out[i] = q[i] + d.qfrc_inverse / m.actuator_gainprm[:, 0]
    return q, qd, qdd, out


def test_position_feature_network_matches_the_inverse_model_better():
    """On a smooth trajectory inside the training range, ``baxter-position`` predicts
    the motor position of the exact inverse model (MuJoCo C) better on every joint
    and over three times better on average than the paper's network, and its mean
    error is under a fifth of the dynamics part ``θ_m − θ``."""
    q, qd, qdd, target = _inverse_model_targets(np.arange(0, 10, 0.02))
    rms = {}
    for name in ("baxter", "baxter-position"):
        net, params, _ = checkpoint.shipped(name)
        f = jax.jit(jax.vmap(lambda a, b, c, net=net, p=params: net.apply(p, a, b, a, c)))
        pred = np.asarray(f(*(jnp.asarray(x, jnp.float32) for x in (qd, q, qdd))))
        rms[name] = np.sqrt(np.mean((pred - target) ** 2, axis=0))
    dynamics = np.sqrt(np.mean((target - q) ** 2, axis=0))
    assert np.all(rms["baxter-position"] < rms["baxter"])
    assert np.mean(rms["baxter-position"]) < 0.33 * np.mean(rms["baxter"])
    assert np.mean(rms["baxter-position"]) < 0.2 * np.mean(dynamics)


def test_closed_loop_network_is_the_regression_network_with_other_weights():
    """``baxter-rethink-closed-loop`` (``nacjax train-closed-loop``) starts from
    ``baxter-rethink`` and trains only the regressor's weights: the same shape, input
    statistics and output layer, other weights."""
    net, params, cfg = checkpoint.shipped("baxter-rethink-closed-loop")
    start_net, start, _ = checkpoint.shipped("baxter-rethink")
    assert net.config == start_net.config
    np.testing.assert_array_equal(np.asarray(params.a), np.asarray(start.a))
    for x, y in zip(
        jax.tree_util.tree_leaves(params.regressor["stats"]),
        jax.tree_util.tree_leaves(start.regressor["stats"]),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    moved = [
        float(np.max(np.abs(np.asarray(x) - np.asarray(y))))
        for x, y in zip(
            jax.tree_util.tree_leaves(params.regressor["weights"]),
            jax.tree_util.tree_leaves(start.regressor["weights"]),
            strict=True,
        )
    ]
    assert min(moved) > 0
    assert cfg["closed_loop"]["n_train"] >= 1
