"""Closed-loop training of the regressor: its gradient against finite differences, the
weights it keeps against an independent rerun of the held-out rollouts, and its
refusals."""

import json

import jax
import numpy as np
import pytest

from nacjax.experiments import get_config, with_overrides
from nacjax.scenario.program import run_configs
from nacjax.training.closed_loop import (
    HELDOUT_SEED,
    ClosedLoopConfig,
    ClosedLoopError,
    ensemble,
    train_closed_loop,
)

SMALL = ClosedLoopConfig(
    iterations=2, n_train=2, n_heldout=2, duration_s=0.5, eval_every=1, grad_check=2
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("closed-loop")
    report = train_closed_loop(get_config("baxter-exp1"), out, SMALL, progress=False)
    return out, report


def test_gradient_matches_finite_differences(trained):
    _, report = trained
    check = report["grad_check"]
    assert check["n_checked"] == 2
    assert check["max_rel_error"] < 0.1, check


def test_kept_network_gives_the_reported_heldout_error(trained):
    """The held-out rollouts rerun through the experiment path (MuJoCo C on the CPU, a
    gap through MJX) with the saved network give the error the report kept."""
    out, report = trained
    assert (out / "network" / "config.json").exists()
    assert (
        json.loads((out / "report.json").read_text())["best_iteration"] == report["best_iteration"]
    )
    base = with_overrides(
        get_config("baxter-exp1", network=str(out)), {"run.duration_s": SMALL.duration_s}
    )
    configs = ensemble(base, range(HELDOUT_SEED, HELDOUT_SEED + SMALL.n_heldout), SMALL)
    _, _, log, _ = run_configs(configs)
    k = base.metric_stride()
    e = np.asarray(jax.device_get(log.e), np.float64)[:, ::k]
    fro = np.sqrt(np.sum(e**2, axis=(1, 2)))
    np.testing.assert_allclose(np.mean(fro), report["heldout_best"], rtol=1e-3)
    assert report["heldout_best"] <= report["heldout_start"]


def test_refuses_a_scenario_that_learns_online(tmp_path):
    with pytest.raises(ClosedLoopError, match="fast loop alone"):
        train_closed_loop(get_config("baxter-exp2"), tmp_path, SMALL, progress=False)


def test_refuses_bad_settings():
    with pytest.raises(ClosedLoopError, match="gap"):
        ClosedLoopConfig(gap=1.5)
    with pytest.raises(ClosedLoopError, match="n_train"):
        ClosedLoopConfig(n_train=0)


def test_per_joint_loss_is_one_at_the_start(tmp_path):
    """The per-joint loss divides each joint's error by the starting weights' error on
    the same rollout: 1 for the starting weights (to float32 rounding: the scale comes
    from another compiled program), on the training and the held-out rollouts alike."""
    cl = ClosedLoopConfig(
        iterations=1, n_train=2, n_heldout=2, duration_s=0.5, grad_check=0, loss="per-joint"
    )
    report = train_closed_loop(get_config("baxter-exp1"), tmp_path, cl, progress=False)
    assert report["history"][0]["train"] == pytest.approx(1.0, abs=1e-5)
    assert report["heldout_start"] == pytest.approx(1.0, abs=1e-5)
    assert report["heldout_unit"] != "rad"
