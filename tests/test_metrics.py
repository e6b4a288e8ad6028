"""Error metrics against sums written out by hand: windows, block sums, metric stride."""

import types

import jax.numpy as jnp
import numpy as np

from nacjax import metrics
from nacjax.experiments import get_config
from nacjax.loops.slow import summarize_block

RNG = np.random.default_rng(0)


def test_window_frobenius_by_hand():
    t = np.arange(10) * 0.5
    e = RNG.normal(size=(10, 2))
    got = metrics.window_frobenius(t, e, [(0.0, 2.0), (2.0, 5.0)])
    first = np.sqrt(sum(e[k, j] ** 2 for k in range(4) for j in range(2)))  # t = 0 .. 1.5
    second = np.sqrt(sum(e[k, j] ** 2 for k in range(4, 10) for j in range(2)))
    np.testing.assert_allclose(got, [first, second], rtol=1e-12)


def test_per_joint_norms_by_hand():
    e = np.array([[0.1, -0.5], [-0.3, 0.2], [0.2, 0.1]])
    out = metrics.per_joint_norms(e)
    np.testing.assert_allclose(
        out["l2"], [np.sqrt(0.01 + 0.09 + 0.04), np.sqrt(0.25 + 0.04 + 0.01)]
    )
    np.testing.assert_allclose(out["linf"], [0.3, 0.5])


def test_block_sums_use_every_stride_th_tick_and_windows_add_them_up():
    """Blocks of 10 ticks at a stride of 5 (500 Hz control, 100 Hz metric): each block
    sums e² at its ticks 0 and 5 only; the windows add the blocks that end inside them."""
    bt, stride, n_blocks = 10, 5, 6
    e_full = RNG.normal(size=(n_blocks * bt, 3)).astype(np.float32)
    sums = []
    for b in range(n_blocks):
        ks = b * bt + np.arange(bt)
        log = types.SimpleNamespace(
            e=jnp.asarray(e_full[ks]), theta_m=jnp.zeros((bt, 3)), a_norm=jnp.ones(bt)
        )
        block = summarize_block(log, jnp.asarray(ks), stride)
        by_hand = [sum(e_full[k, j] ** 2 for k in ks if k % 5 == 0) for j in range(3)]
        np.testing.assert_allclose(np.asarray(block.e_sq), by_hand, rtol=1e-5)
        np.testing.assert_allclose(np.asarray(block.e_abs_max), np.abs(e_full[ks]).max(0))
        sums.append(np.asarray(block.e_sq))
    block_s = 0.02  # 10 ticks at 500 Hz
    got = metrics.block_window_frobenius(np.array(sums), block_s, [(0.0, 0.04), (0.04, 0.12)])
    ticks_100hz = np.arange(0, n_blocks * bt, 5)
    first = np.sqrt(np.sum(e_full[ticks_100hz[ticks_100hz < 20]] ** 2))
    second = np.sqrt(np.sum(e_full[ticks_100hz[ticks_100hz >= 20]] ** 2))
    np.testing.assert_allclose(got, [first, second], rtol=1e-5)


def test_scenario_samples_at_the_metric_rate():
    cfg = get_config("baxter-exp1-ideal")
    assert cfg.run.control_hz == 500 and cfg.run.metric_hz == 100
    t = np.arange(50) / 500.0
    e = np.arange(50, dtype=np.float64)[:, None]
    ts, es = cfg.samples(t, e)
    np.testing.assert_allclose(ts, np.arange(10) * 0.01, atol=1e-12)
    np.testing.assert_array_equal(es[:, 0], np.arange(0, 50, 5))
