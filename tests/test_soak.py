"""A short soak: 30 simulated seconds of ``baxter-soak`` with six payloads, sensor noise
and nine regressor updates (the hour-long run is ``python benchmarks/soak.py``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from nacjax import experiments as ex

SHORT_SOAK = {
    "duration_s": 30.0,
    "window_s": 2.5,
    "payload_s": 2.5,
    "payload_change_s": 5.0,
    "adapt_on_s": 5.0,
    "collect_on_s": 5.0,
    "first_update_s": 7.5,
    "slow_period_s": 2.5,
    "buffer_s": 2.5,
    "update_steps": 20,
}


@pytest.fixture(scope="module")
def soak(tmp_path_factory):
    out = tmp_path_factory.mktemp("soak")
    return out, ex.run_experiment("baxter-soak", out, SHORT_SOAK, progress=False).metrics


def test_short_soak_stays_bounded(soak):
    out, m = soak
    assert not m["diverged"]
    assert m["max_abs_error"] < 1.0  # rad; the joint ranges are 3-6 rad
    assert all(np.isfinite(m["frobenius"])) and len(m["frobenius"]) == 12
    a = np.asarray(m["a_norm"])
    assert np.all(np.abs(a / a[0] - 1.0) < 0.1)  # σ-modification: â stays near its start
    assert m["law"] == "sigma"
    assert json.loads((out / "metrics.json").read_text())["updates"] == m["updates"]
    assert (out / "soak.png").stat().st_size > 0


def test_short_soak_runs_every_update_and_changes_every_payload(soak):
    _, m = soak
    # updates due at 7.5, 10, ..., 27.5 s (none at the final block)
    assert m["updates"]["run"] == 9
    change = np.asarray(m["updates"]["weight_change"])
    assert np.all(np.isfinite(change)) and np.all(change >= 0)
    assert m["updates"]["accepted"] == int(np.sum(change > 0)) >= 1
    # |‖w₁‖ - ‖w₀‖| <= ‖w₁ - w₀‖: the weight norm moves no more than the updates did
    r = np.asarray(m["regressor_norm"])
    assert abs(r[-1] - r[0]) <= change.sum() + 1e-5
    events = m["payload_events"]
    np.testing.assert_allclose(events["time_s"], [2.5, 7.5, 12.5, 17.5, 22.5, 27.5])
    assert events["mass_kg"][0] == pytest.approx(0.6)
    assert len(set(np.round(events["mass_kg"], 6))) == 6
    assert all(0.0 <= kg <= 1.5 for kg in events["mass_kg"])


def test_soak_config_is_checked():
    with pytest.raises(ex.ConfigError, match="payload_change_s must be finite and > 0"):
        ex.get_config("baxter-soak", {"payload_change_s": 0.0})
    with pytest.raises(ex.ConfigError, match="payload_s must be finite"):
        ex.get_config("baxter-soak", {"payload_s": "inf"})
