"""The supervisor takes over from an adaptive controller made to run away (the law's
gain ×5000 on the pendulum): from the tick it trips, the command is the PD baseline's
(eq. 4, recomputed here from the log), ``â`` is back at its initial value, and the error
settles to PD's own; without it the same run leaves the bound."""

import numpy as np
import pytest

from nacjax.controllers.supervisor import takeover
from nacjax.scenario.program import run_configs
from nacjax.scenario.run import get_config

RUNAWAY = {
    "law.P": 50.0,
    "law.adapt_on_s": 0.0,
    "schedule.online_learning": False,
    "run.duration_s": 10.0,
    "controller.supervisor_bound": 0.4,
}


def _run(**fields):
    cfg = get_config("pendulum-friction", {**RUNAWAY, **fields})
    _, _, logs, _ = run_configs([cfg])
    return cfg, {
        k: np.asarray(getattr(logs, k)[0], np.float64)
        for k in ("t", "e", "s", "q_d", "theta_m", "saturated", "fault", "a_norm")
    }


@pytest.fixture(scope="module")
def runs():
    return {
        "free": _run(),
        "supervised": _run(**{"controller.supervisor": True}),
        "pd": _run(**{"controller.kind": "pd"}),
    }


def test_supervisor_hands_over_to_pd(runs):
    _, free = runs["free"]
    cfg, sup = runs["supervised"]
    _, pd = runs["pd"]
    assert np.abs(free["e"]).max() > 1.0  # the run away, unsupervised
    when = takeover(sup["fault"], sup["t"])
    assert when is not None and when < 2.0
    after = sup["t"] > when + 1e-9
    # PD's command from the log: θ_d − K1 e − K2 ė, with ė = s − Λ e
    k1, k2 = cfg.controller.k1[0], cfg.controller.k2[0]
    lam = cfg.controller.lam[0]
    e = sup["e"][:, 0]
    edot = sup["s"][:, 0] - lam * e
    pd_cmd = sup["q_d"][:, 0] - k1 * e - k2 * edot
    free_ticks = after & (sup["saturated"] == 0)
    assert free_ticks.sum() > 500
    np.testing.assert_allclose(sup["theta_m"][free_ticks, 0], pd_cmd[free_ticks], atol=2e-5)
    # â is back at its initial value and stays there
    assert np.allclose(sup["a_norm"][after][1:], sup["a_norm"][0], rtol=1e-6)
    # the error settles to PD's own over the last 5 s
    last = sup["t"] >= 5.0
    assert np.abs(sup["e"][last]).max() < 1.5 * np.abs(pd["e"][last]).max() + 1e-3
    assert np.abs(sup["e"]).max() < cfg.controller.supervisor_bound + 0.05


def test_a_run_away_is_reproducible(runs):
    """The diverging configuration run again, in the same batch (beside another
    rollout), gives the same numbers bit for bit. (A batch of another size may not:
    XLA vectorises it otherwise, float32 rounding differs by ~5e-7 rad in the first
    ticks, and a run that diverges amplifies that.)"""
    cfg = get_config("pendulum-friction", RUNAWAY)
    other = get_config("pendulum-friction", {**RUNAWAY, "reference.amplitude": 0.3})
    logs = [run_configs([other, cfg])[2] for _ in range(2)]
    e = [np.asarray(x.e[1], np.float64) for x in logs]
    assert np.abs(e[0]).max() > 1.0  # it does run away
    np.testing.assert_array_equal(e[0], e[1])
    np.testing.assert_array_equal(np.asarray(logs[0].theta_m), np.asarray(logs[1].theta_m))
