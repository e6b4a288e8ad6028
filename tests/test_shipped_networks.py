"""The networks shipped in assets/networks/ load, and the train command reproduces them."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nacjax import checkpoint, learning, networks, plants


@pytest.mark.parametrize("name, n", [("baxter", 7), ("pendulum", 1)])
def test_shipped_network_loads(name, n):
    net, params, cfg = checkpoint.shipped(name)
    assert net.config == networks.NetworkConfig(n_joints=n)
    assert cfg["train"]["epochs"] == learning.NETWORK_DEFAULTS[name].epochs
    x = [jnp.zeros(n)] * 4
    assert np.all(np.isfinite(np.asarray(net.apply(params, *x))))
    report = json.loads(plants.asset_path(f"networks/{name}/report.json").read_text())
    assert max(report["test"]["normalised_error_per_joint"]) < 0.1


def test_train_command_reproduces_the_shipped_pendulum_network(tmp_path):
    """Same command, same seed: the same network (bit-identical on the machine that
    trained it; on another CPU the float32 reductions may round differently, so
    the check is on the predictions)."""
    report = learning.train_plant(tmp_path, plant="pendulum", progress=False)
    net, ours, _ = checkpoint.restore(tmp_path / "network")
    _, shipped, _ = checkpoint.shipped("pendulum")
    ds = learning.Dataset.load(tmp_path / "dataset.npz")
    x = jnp.asarray(np.stack([ds.qd[0], ds.q[0], ds.qd[0], ds.qdd[0]], axis=1)[::10])
    pred = jax.vmap(lambda xi, p: net.apply(p, *xi), in_axes=(0, None))
    np.testing.assert_allclose(pred(x, ours), pred(x, shipped), atol=2e-3)
    assert report["epochs"] == learning.NETWORK_DEFAULTS["pendulum"].epochs
