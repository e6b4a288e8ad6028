"""The benchmark's CPU baselines (MuJoCo C physics, controller and adaptation law in
NumPy) against the nacjax program: an independent implementation of the same
closed loop, so they agree to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest

from nacjax.bench.baselines import run_baseline
from nacjax.bench.suite import _config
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
    cfg = _config("adaptive", SHORT)  # payload and adaptation, no slow update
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
