"""A robot of the user's own through every command: ``nacjax train --model``, then the
exp1 and pendulum protocols and a sweep of exp2 with ``--model --network``; a model and
network that do not fit together, a payload the model has no body for and a
reference outside the joint range are each one message before anything compiles."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from models import TWO_LINK

from nacjax import experiments as ex
from nacjax import plants, training
from nacjax.cli import main as cli_main

SHORT_EXP2 = [
    "duration_s=2",
    "window_s=0.5",
    "payload_s=0.5",
    "adapt_on_s=1",
    "collect_on_s=1",
    "first_update_s=1.5",
    "slow_period_s=0.5",
    "buffer_s=0.5",
    "update_steps=5",
]
SHORT_PENDULUM = [
    "duration_s=2",
    "window_s=0.5",
    "friction_switch_s=0.5",
    "adapt_on_s=1",
    "collect_on_s=1",
    "first_update_s=1.5",
    "slow_period_s=0.5",
    "latency_s=0",
    "buffer_s=0.5",
    "update_steps=5",
]


def _sets(items):
    return [a for s in items for a in ("--set", s)]


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """``(model, network folder)``: the two-link arm and a network trained on it."""
    d = tmp_path_factory.mktemp("arm")
    model = d / "arm.xml"
    model.write_text(TWO_LINK)
    training.train_plant(
        d / "net",
        model=model,
        train_config=training.TrainConfig(epochs=1, batch_size=64),
        n_traj=4,
        n_samples=300,
        progress=False,
    )
    return model, d / "net"


def test_the_paper_protocols_and_a_sweep_run_on_an_arm_of_ones_own(arm, tmp_path, capsys):
    model, net = arm
    own = ["--model", str(model), "--network", str(net), "--quiet"]
    out = tmp_path / "exp1"
    assert (
        cli_main(["experiment", "baxter-exp1", "--out", str(out), *own, *_sets(["duration_s=1"])])
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["joints"] == ["j1", "j2"] and (out / "tracking.png").stat().st_size > 0
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["plant"]["model"] == str(model) and cfg["plant"]["drive"] == "ideal"
    # the default velocity gains are capped for this light arm: PD is not pinned at a limit
    assert m["controllers"]["pd"]["saturated_fraction"] < 0.5
    assert not any(w.startswith("PD:") for w in m.get("warnings", []))

    # exp2 runs below as the sweep's scenario; the pendulum protocol here
    out = tmp_path / "pendulum-friction"
    argv = ["experiment", "pendulum-friction", "--out", str(out), *own, *_sets(SHORT_PENDULUM)]
    assert cli_main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["systems"]) == {"I", "II"}
    assert all(math.isfinite(x) for x in m["systems"]["I"]["frobenius"])
    assert len(m["systems"]["I"]["updates"]) >= 1
    assert (out / "tracking_error.png").stat().st_size > 0

    grid = tmp_path / "grid.json"
    grid.write_text(json.dumps({"slow_period_s": [0.5, 1.0]}))
    out = tmp_path / "sweep"
    argv = ["sweep", "--scenario", "baxter-exp2", "--grid", str(grid), "--out", str(out)]
    capsys.readouterr()
    assert cli_main([*argv, *own[:-1], *_sets(SHORT_EXP2)]) == 0
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [r["slow_period_s"] for r in rows] == [0.5, 1.0]
    assert all(math.isfinite(x) for r in rows for x in r["frobenius"])
    # one chunk: the simulated time reached is shown, not a bar that waits at 0 %
    err = capsys.readouterr().err
    assert "2 / 2 s simulated (100 %)" in err and "sweep chunks" not in err


def test_gains_too_strong_for_the_arm_are_reported_at_the_end(arm, tmp_path, capsys):
    """The paper's K₂ = 0.1 on this light arm at 100 Hz: the PD command sits at a
    limit on nearly every tick, and the run says so."""
    model, net = arm
    out = tmp_path / "exp1"
    argv = ["experiment", "baxter-exp1", "--out", str(out), "--model", str(model)]
    argv += ["--network", str(net), "--quiet", *_sets(["duration_s=1", "controller.k2=0.1"])]
    assert cli_main(argv) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["controllers"]["pd"]["saturated_fraction"] > 0.5
    assert "PD: the command was at a position or rate limit" in capsys.readouterr().err


def _refused(capsys, argv, match):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_what_does_not_fit_is_one_message_before_anything_runs(arm, tmp_path, capsys):
    model, net = arm
    out = tmp_path / "o"
    base = ["experiment", "baxter-exp1", "--out", str(out), "--model", str(model)]
    # a network for another joint count (the shipped pendulum's; the scenario's own Baxter one)
    _refused(capsys, [*base, "--network", "pendulum"], "is for 1 joint(s)")
    _refused(capsys, base, "nacjax train --model")
    # a payload and no body to carry it
    bare = tmp_path / "bare.xml"
    bare.write_text(TWO_LINK.replace('<body name="payload" pos="0 0 -0.3"/>', ""))
    exp2 = ["experiment", "baxter-exp2", "--out", str(out), "--model", str(bare)]
    _refused(capsys, [*exp2, "--network", str(net)], "has no body named 'payload'")
    # a reference the arm cannot follow (j1's range is ±1.5 rad)
    pend = ["experiment", "pendulum-friction", "--out", str(out), "--model", str(model)]
    _refused(capsys, [*pend, "--network", str(net), "--set", "amplitude=1.6"], "joint range of j1")
    assert not out.exists()  # nothing written for a run that never started


def test_a_model_of_ones_own_gets_gains_for_its_joints(arm):
    """Baxter's seven per-joint gains become their median per joint of the arm; the
    velocity gains are capped at half the sampled-loop bound, which for one joint is
    ``2 I / (k_p Δt)`` with the inertia ``I`` the MJCF states."""
    model, net = arm
    cfg = ex.get_config("baxter-exp2", model=model, network=net)
    assert cfg.controller.lam == (10.0, 10.0)  # median of (3, 6, 3, 20, 10, 10, 10)
    cap = 0.5 * plants.velocity_gain_bound(model, 0.01)
    assert np.allclose(cfg.controller.k2, np.minimum(0.1, cap))
    assert np.allclose(cfg.controller.ks, np.minimum(0.01, cap))
    assert cfg.plant.drive == "ideal"
    # the pendulum: I = 1/3 m L² = 0.0833 kg m², k_p = 50 N m/rad (assets/pendulum.xml)
    bound = plants.velocity_gain_bound(plants.asset_path("pendulum.xml"), 0.01)
    assert bound == pytest.approx([2 * (1.0 * 0.5**2 / 3) / (50 * 0.01)], rel=1e-6)
