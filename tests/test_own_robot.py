"""A robot of the user's own through every command: ``nacjax train --model``, then the
exp1 and pendulum protocols and a sweep of exp2 with ``--model --network``; a model and
network that do not fit together, a payload the model has no body for and a
reference outside the joint range are each one message before anything compiles."""

from __future__ import annotations

import json
import math

import pytest
from models import TWO_LINK

from nacjax import experiments as ex
from nacjax import plants, training
from nacjax.adaptation import sampled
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
    written = json.loads((out / "config.json").read_text())
    cfg = written["config"]
    assert cfg["plant"]["model"] == str(model) and cfg["plant"]["drive"] == "ideal"
    # only the deviations that apply: not Baxter's drive and network, which it does not use
    deviations = written["deviations_from_paper"]
    assert "plant.model" in deviations
    assert "plant.drive" not in deviations and "controller.network" not in deviations
    # the exact model's row beside PD's and the network's
    assert (
        len(m["controllers"]["exact"]["l2"]) == 2 and len(m["improvement_percent"]["exact_l2"]) == 2
    )
    assert "exact model ℓ2" in (out / "table.md").read_text()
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
    # no network where the protocol learns one online (exp1 runs rigid-plus instead)
    learning = ["experiment", "baxter-exp2", "--out", str(out), "--model", str(model)]
    _refused(capsys, learning, "nacjax train --model")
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
    velocity gains are capped at half the largest the sampled loop carries (each
    joint's linear loop: its inertia with the other links free, its spring)."""
    model, net = arm
    cfg = ex.get_config("baxter-exp2", model=model, network=net)
    assert cfg.controller.lam == (10.0, 10.0)  # median of (3, 6, 3, 20, 10, 10, 10)
    loops = plants.joint_loops(plants.load_plant(model))
    c = cfg.controller
    for ks, k2, lam, j in zip(c.ks, c.k2, c.lam, loops, strict=True):
        assert 0 < ks <= 0.01 and 0 < k2 <= 0.1
        assert sampled.feedback_radius([j], 0.01, lam, 2 * ks) <= 1.0 + 1e-9
        assert sampled.feedback_radius([j], 0.01, 0.2 / 0.1, 2 * k2) <= 1.0 + 1e-9
    assert cfg.plant.drive == "ideal"
    # the pendulum, one joint: I = 1/3 m L² = 0.0833 kg m², k_p = 50 N m/rad
    (pend,) = plants.joint_loops(plants.pendulum())
    assert pend.inertia == pytest.approx(1.0 * 0.5**2 / 3, rel=1e-6)
    assert pend.stiffness == 50.0 and pend.damping_ratio == 0.0


def test_a_rate_the_sampled_loop_cannot_carry_is_refused_before_compiling(tmp_path):
    """A velocity gain above the held command's bound at 100 Hz: one message naming the
    joints, the gain each would carry and a rate at which the loop would be stable; at
    that rate the same config passes (the loop itself against scipy:
    tests/test_sampled_loop.py)."""
    model = tmp_path / "arm.xml"
    model.write_text(TWO_LINK)
    kw = {"model": model, "network": "exact"}
    cfg = ex.get_config("baxter-exp1", {"controller.ks": 0.05}, **kw)
    with pytest.raises(ex.ConfigError, match=r"at 100 Hz the sampled loop cannot be stable") as err:
        cfg.preflight()
    msg = str(err.value)
    assert "j2: K_s = 0.05" in msg and "stable below K_s" in msg
    rate = float(msg.split("--set run.control_hz=")[1].split(")")[0])
    assert rate > 100
    ex.get_config("baxter-exp1", {"controller.ks": 0.05, "run.control_hz": rate}, **kw).preflight()


def test_the_worse_than_pd_warning_names_the_part_that_holds_it_back():
    """With the exact model's row beside it: where the exact model loses to PD too, the
    form and rate; where it wins, the network or its law; no warning where every joint
    is better than PD."""
    from nacjax.experiments.warnings import worse_than_pd_warnings as worse

    joints = ("j1", "j2")
    form = worse({"l2": [10, -5], "exact_l2": [20, -1]}, joints, True)
    assert "worse than PD on j2" in form[0] and "form and the control rate" in form[0]
    net = worse({"l2": [-10, 5], "exact_l2": [20, 30]}, joints, False)
    assert "the network or its law" in net[0] and "--position-feature" in net[0]
    assert worse({"l2": [1, 2], "exact_l2": [-1, 2]}, joints, True) == []
    # the hint names a rate that works, and not the form already in use
    hint = worse({"l2": [-1]}, ("j1",), True, "desired", [200.0])[0]
    assert "--set run.control_hz=200" in hint and "controller.form=paper" in hint
    assert "form=desired" not in hint
    none = worse({"l2": [-1]}, ("j1",), True, "paper", [])[0]
    assert "controller.form=desired" in none and "lower gains" in none


def test_the_rate_a_hint_names_is_one_the_scenario_takes():
    """A 2 ms model at 100 Hz: 250 Hz is a whole number of timesteps per tick but not a
    multiple of the 100 Hz buffer, so it is not offered; 200 Hz is."""
    from nacjax.scenario import rate_check

    cfg = ex.get_config("baxter-exp1", {"plant.drive": "ideal"})
    plant = cfg.make_plant()
    assert rate_check.accepted_rate(cfg, plant, 200.0)
    assert not rate_check.accepted_rate(cfg, plant, 250.0)
    assert all(rate_check.accepted_rate(cfg, plant, r) for r in rate_check.faster_rates(cfg, plant))


def test_an_arm_given_no_network_runs_nacjax_rigid_plus_where_it_applies(tmp_path):
    """``--model`` without ``--network``: the comparison's recommended controller
    (``rigid-plus``: the rigid-body regressor with friction and spring columns, Slotine-Li's
    rate) where the protocol learns no regressor online and the arm has no gravity
    compensation; a network given, online learning, or gravity compensation leave the
    scenario's network (whose mismatch with the arm is then the error)."""
    from nacjax import networks
    from nacjax.scenario.own_arm import RIGID_PLUS

    model = tmp_path / "arm.xml"
    model.write_text(TWO_LINK)
    cfg = ex.get_config("baxter-exp1", model=model)
    assert cfg.controller.network == networks.RIGID_BODY_PLUS
    assert (cfg.law.P, cfg.law.modifications) == (RIGID_PLUS["law.P"], "tail_gain")
    baxter = ex.get_config("baxter-exp1")
    given = ex.get_config("baxter-exp1", model=model, network="servo-arm")
    assert given.controller.network == "servo-arm" and given.law == baxter.law
    learning = ex.get_config("baxter-exp2", model=model)
    assert learning.controller.network == ex.get_config("baxter-exp2").controller.network
    held = tmp_path / "held.xml"
    held.write_text(TWO_LINK.replace('<body name="l1">', '<body name="l1" gravcomp="1">'))
    assert ex.get_config("baxter-exp1", model=held).controller.network == baxter.controller.network
