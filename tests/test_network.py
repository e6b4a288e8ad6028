"""The regressor network: shapes, the (regressor, a) split, any number of joints."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nacjax import networks


@pytest.mark.parametrize("n", [1, 3, 7])
def test_shapes_and_output(n):
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=n))
    params = net.init(jax.random.PRNGKey(0))
    x = [jnp.full((n,), v) for v in (0.1, 0.2, 0.3, 0.4)]
    Y = jax.jit(net.regressor)(params.regressor, *x)
    assert Y.shape == (n, 200)
    np.testing.assert_allclose(net.apply(params, *x), Y @ params.a, rtol=1e-6)
    assert params.a.shape == (200,)


def test_paper_layer_sizes():
    """Table I of the paper: learnable sizes of the 7-joint network."""
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=7))
    w = net.init(jax.random.PRNGKey(0)).regressor["weights"]
    assert w["fc1"]["kernel"].shape == (14, 100)
    assert w["fc2"]["kernel"].shape == (100, 100)
    assert w["fc3"]["kernel"].shape == (100, 7)
    assert w["conv1"]["kernel"].shape == (3, 100)
    assert w["conv2"]["kernel"].shape == (100, 200)
    counts = networks.count_parameters(net.init(jax.random.PRNGKey(0)))
    assert counts == {
        "regressor": 14 * 100 + 100 + 100 * 100 + 100 + 700 + 7 + 300 + 100 + 20000 + 200,
        "a": 200,
    }


def test_convolutions_are_shared_across_joints():
    """Swapping two joints' per-joint channels swaps their rows of Y (same 1×1 conv)."""
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=3, symmetric_velocity=False))
    params = net.init(jax.random.PRNGKey(1))
    r = params.regressor
    q = jnp.array([0.1, -0.2, 0.3])
    qd2 = jnp.array([0.0, 0.1, 0.2])
    qd1 = jnp.array([0.5, -0.5, 0.25])
    qdd = jnp.array([1.0, 2.0, -1.0])
    Y = net.regressor(r, qd1, q, qd2, qdd)
    # Same FC input, but swap joints 0 and 2 of the per-joint channels and of fc3's output rows
    w = jax.tree_util.tree_map(lambda x: x, r["weights"])
    w["fc3"]["kernel"] = w["fc3"]["kernel"][:, ::-1]
    w["fc3"]["bias"] = w["fc3"]["bias"][::-1]
    Y2 = net.regressor({**r, "weights": w}, qd1[::-1], q, qd2, qdd[::-1])
    np.testing.assert_allclose(Y2, Y[::-1], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("n", [1, 3])
def test_symmetric_velocity_slots_split_the_sensitivity_evenly(n):
    """With ``symmetric_velocity`` Y is unchanged by exchanging θ̇₁ and θ̇₂, so at
    θ̇₁ = θ̇₂ (all training data) each slot carries exactly half of the summed
    sensitivity; the plain network splits it arbitrarily."""
    key = jax.random.PRNGKey(3)
    rng = np.random.default_rng(0)
    q, v, qdd = (jnp.asarray(rng.normal(size=n), jnp.float32) for _ in range(3))
    v2 = jnp.asarray(rng.normal(size=n), jnp.float32)
    for sym in (True, False):
        net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=n, symmetric_velocity=sym))
        p = net.init(key)
        f = lambda a, b, net=net, p=p: net.apply(p, a, q, b, qdd)  # noqa: E731
        j1 = jax.jacobian(f, argnums=0)(v, v)
        j2 = jax.jacobian(f, argnums=1)(v, v)
        if sym:
            np.testing.assert_allclose(f(v, v2), f(v2, v), rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(j1, j2, rtol=1e-4, atol=1e-6)
        else:
            assert not np.allclose(j1, j2, rtol=1e-2)


@pytest.mark.parametrize(
    "cfg",
    [
        {"n_joints": 1},
        {"n_joints": 7},
        {"n_joints": 7, "symmetric_velocity": False},
        {"n_joints": 7, "n_features": 50, "position_feature": True},
    ],
)
def test_sample_regressor_is_the_regressor_at_equal_velocities(cfg):
    """The one-pass ``sample_regressor`` (the slow update's) gives the full regressor at
    θ̇₁ = θ̇₂, and so does its gradient with respect to the weights."""
    net = networks.RegressorNetwork(networks.NetworkConfig(**cfg))
    params = net.init(jax.random.PRNGKey(4))
    n = net.config.n_joints
    rng = np.random.default_rng(2)
    q, qd, qdd = (jnp.asarray(rng.normal(size=(16, n)), jnp.float32) for _ in range(3))

    def full(w):
        reg = {**params.regressor, "weights": w}
        return jax.vmap(lambda a, b, c: net.regressor(reg, b, a, b, c) @ params.a)(q, qd, qdd)

    def one(w):
        reg = {**params.regressor, "weights": w}
        return jax.vmap(lambda a, b, c: net.sample_regressor(reg, a, b, c) @ params.a)(q, qd, qdd)

    w = params.regressor["weights"]
    np.testing.assert_allclose(one(w), full(w), rtol=1e-6, atol=1e-7)
    g_full = jax.grad(lambda w: jnp.sum(jnp.sin(full(w))))(w)
    g_one = jax.grad(lambda w: jnp.sum(jnp.sin(one(w))))(w)
    for a, b in zip(
        jax.tree_util.tree_leaves(g_one), jax.tree_util.tree_leaves(g_full), strict=True
    ):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_regressor_params_do_not_contain_a():
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=2))
    params = net.init(jax.random.PRNGKey(0))
    x = [jnp.ones(2)] * 4
    g = jax.grad(lambda reg: jnp.sum(net.regressor(reg, *x)))(params.regressor)
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree_util.tree_leaves(g))
    ga = jax.grad(lambda a: jnp.sum(net.apply(params.replace(a=a), *x)))(params.a)
    assert ga.shape == (200,)
    # a is not inside the regressor: for any a the output is Y a
    a2 = jax.random.normal(jax.random.PRNGKey(1), params.a.shape)
    Y = np.asarray(net.regressor(params.regressor, *x))
    np.testing.assert_allclose(
        np.asarray(net.apply(params.replace(a=a2), *x)), Y @ np.asarray(a2), rtol=1e-5, atol=1e-6
    )


@pytest.mark.parametrize("bad", [{"n_joints": 0}, {"n_features": -1}, {"activation": "cosine"}])
def test_bad_config(bad):
    with pytest.raises(ValueError, match="NetworkConfig"):
        networks.NetworkConfig(**bad)


@pytest.mark.parametrize("n", [1, 7])
def test_position_feature_is_the_first_column(n):
    """With ``position_feature`` Y's first column is θ itself (raw), its entry of a
    starts at 1, and the layers give the other N − 1 columns: a network whose
    layer features are scaled out reproduces θ_m = θ exactly."""
    cfg = networks.NetworkConfig(n_joints=n, n_features=50, position_feature=True)
    net = networks.RegressorNetwork(cfg)
    params = net.init(jax.random.PRNGKey(0))
    rng = np.random.default_rng(1)
    q, qd, qdd = (jnp.asarray(rng.normal(size=n), jnp.float32) for _ in range(3))
    Y = net.regressor(params.regressor, qd, q, qd, qdd)
    assert Y.shape == (n, 50)
    np.testing.assert_array_equal(np.asarray(Y[:, 0]), np.asarray(q))
    assert float(params.a[0]) == 1.0
    only_q = params.replace(a=jnp.zeros(50).at[0].set(1.0))
    np.testing.assert_array_equal(np.asarray(net.apply(only_q, qd, q, qd, qdd)), np.asarray(q))
    last = "conv2" if n > 1 else "fc3"
    assert params.regressor["weights"][last]["kernel"].shape[-1] == 49


def test_position_feature_needs_two_columns():
    with pytest.raises(ValueError, match="position_feature"):
        networks.NetworkConfig(n_features=1, position_feature=True)
