"""The benchmark's CPU baselines (MuJoCo C physics, controller and adaptation law in
NumPy) against the nacjax program: an independent implementation of the same
closed loop, so they agree to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest

from nacjax.bench.baselines import run_baseline
from nacjax.bench.workloads import workload_config
from nacjax.experiments import batch_inputs, program

SHORT = {
    "duration_s": 1.0,
    "payload_s": 0.3,
    "adapt_on_s": 0.3,
    "collect_on_s": 0.3,
    "first_update_s": 0.5,
    "slow_period_s": 0.5,
    "buffer_s": 0.5,
    "window_s": 0.5,
}


@pytest.fixture(scope="module")
def nacjax_run():
    cfg = workload_config("adaptive", SHORT)  # payload and adaptation, no slow update
    plant, _, fn = program(cfg)
    inputs, schedule = batch_inputs([cfg])
    _, logs, _ = fn(inputs, schedule)
    return cfg, plant, np.asarray(logs.e[0])


@pytest.mark.parametrize("kind,batch", [("sequential", 1), ("threaded", 3)])
def test_baseline_loop_matches_the_nacjax_program(nacjax_run, kind, batch):
    cfg, plant, e_ref = nacjax_run
    net, params = cfg.network_and_params()
    _, e = run_baseline(cfg, plant, net, params, batch, kind, nthread=2)
    assert e.shape == (batch, *e_ref.shape)
    for b in range(batch):
        np.testing.assert_allclose(e[b], e_ref, atol=2e-4)
    assert np.abs(e_ref).max() > 1e-2  # a real tracking error, not a trivial zero


def test_numpy_regressor_matches_the_position_feature_network():
    """The NumPy regressor of the baselines against flax, for the network with θ as
    the first column of Y."""
    import jax
    import jax.numpy as jnp

    from nacjax import checkpoint
    from nacjax.bench.baselines import _np_tree, numpy_regressor

    net, params, _ = checkpoint.shipped("baxter-position")
    rng = np.random.default_rng(0)
    x = [rng.normal(size=(4, 7)).astype(np.float32) for _ in range(4)]
    reg = params.regressor
    ours = numpy_regressor(
        _np_tree(reg["weights"]),
        np.asarray(reg["stats"].mean),
        np.asarray(reg["stats"].std),
        *x,
        position_feature=True,
    )
    ref = jax.vmap(lambda a, b, c, d: net.regressor(reg, a, b, c, d))(*map(jnp.asarray, x))
    np.testing.assert_allclose(ours, np.asarray(ref), rtol=1e-4, atol=1e-5)
    np.testing.assert_array_equal(ours[..., 0], x[1])
