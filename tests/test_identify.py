"""``nacjax identify``: plant parameters recovered from a log the plant itself made
(with sensor noise), the override in experiments, and one message for a bad log."""

import json

import jax
import numpy as np
import pytest

from nacjax import plants
from nacjax.cli import main as cli_main
from nacjax.experiments import get_config
from nacjax.identification import record_log
from nacjax.training.excitation import SinusoidExcitation, sinusoid_commands

# the pendulum as logged: 0.4 kg at the tip, friction, a spring 10 % softer than the model's
TRUE = {"viscous": 0.3, "coulomb": 0.1, "payload_kg": 0.4, "stiffness": 45.0}


@pytest.fixture(scope="module")
def log_path(tmp_path_factory, pendulum):
    truth = plants.nominal(
        pendulum,
        payload_mass=TRUE["payload_kg"],
        payload_time=0.0,
        friction_before=plants.viscous_coulomb(1, TRUE["viscous"], TRUE["coulomb"]),
        stiffness_scale=TRUE["stiffness"] / float(pendulum.stiffness[0]),
        noise_std_q=1e-3,
        noise_std_qd=1e-2,
    )
    excitation = SinusoidExcitation(n_traj=1, n_samples=800, freq_range=(0.3, 2.0), seed=3)
    cmd = sinusoid_commands(np.asarray(pendulum.joint_range), 0.01, excitation)[0]
    path = tmp_path_factory.mktemp("log") / "log.npz"
    # logged by MuJoCo C: a simulator apart from the MJX rollouts the fit runs (and no
    # MJX program to compile for it)
    logged = plants.with_physics(pendulum, "c")
    record_log(logged, truth, cmd, key=jax.random.PRNGKey(1)).save(path)
    return path


def test_identify_recovers_the_parameters_of_a_noisy_log(log_path, tmp_path, capsys):
    out = tmp_path / "id"
    argv = ["identify", "--plant", "pendulum", "--data", str(log_path), "--out", str(out)]
    assert cli_main([*argv, "--params", *TRUE]) == 0
    found = json.loads((out / "identified.json").read_text())
    for name, true in TRUE.items():
        assert found[name] == pytest.approx(true, rel=0.05), name
    report = json.loads((out / "report.json").read_text())
    assert report["initial"] == {
        "viscous": 0.0,
        "coulomb": 0.0,
        "payload_kg": 0.0,
        "stiffness": 50.0,
    }
    # the measurement noise (1e-3 rad) is what is left
    assert report["fit"]["rms_after"] < 2e-3 < 0.1 * report["fit"]["rms_before"]
    assert report["loss"][-1] < report["loss"][0]
    assert (out / "fit.png").stat().st_size > 10_000
    assert "iteration 1/" in capsys.readouterr().err
    # a finished fit is replaced only with --force
    assert cli_main([*argv, "--params", "viscous"]) == 2
    assert "--force" in capsys.readouterr().err

    # the values as overrides: the scenario's plant gets them, its friction on top
    path = str(out / "identified.json")
    base = get_config("pendulum-friction", {"duration_s": 4})
    config = get_config("pendulum-friction", {"duration_s": 4, "plant.identified": path})
    plant = config.make_plant()
    assert float(plant.stiffness[0]) == pytest.approx(found["stiffness"])
    v0, v1 = base.variation(plant), config.identified_variation(plant)
    for before, after in (
        (v0.friction_before, v1.friction_before),
        (v0.friction_after, v1.friction_after),
    ):
        assert float(after.viscous[0]) == pytest.approx(float(before.viscous[0]) + found["viscous"])
        assert float(after.coulomb[0]) == pytest.approx(float(before.coulomb[0]) + found["coulomb"])
    assert float(plants.payload_at(v1, 0.0)) == pytest.approx(found["payload_kg"])


def _log(tmp_path, **arrays):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


T = np.arange(50) * 0.01
GOOD = {"t": T, "theta_m": np.zeros((50, 1)), "q": np.zeros((50, 1))}


@pytest.mark.parametrize(
    "change, plant, match",
    [
        ({"q": np.zeros((49, 1))}, "pendulum", "q must have shape"),
        ({"q": np.full((50, 1), np.nan)}, "pendulum", "non-finite"),
        ({"t": np.arange(50) * 0.0123}, "pendulum", "not a whole multiple"),
        ({"t": np.r_[T[:10], T[11:], 0.6]}, "pendulum", "evenly spaced"),
        ({"theta_m": np.zeros((50, 2)), "q": np.zeros((50, 2))}, "pendulum", "2 joint"),
        ({"theta_m": None}, "pendulum", "missing array"),
    ],
)
def test_a_bad_log_is_one_message(change, plant, match, tmp_path, capsys):
    arrays = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    path = _log(tmp_path, **arrays)
    argv = ["identify", "--plant", plant, "--data", str(path), "--params", "viscous"]
    assert cli_main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "params, match",
    [
        (["servo_tau"], "command path"),
        (["damping", "viscous"], "cannot be told apart"),
    ],
)
def test_what_cannot_be_identified_is_one_message(params, match, tmp_path, capsys):
    path = _log(tmp_path, **GOOD)
    argv = ["identify", "--plant", "pendulum", "--data", str(path), "--out", str(tmp_path / "o")]
    assert cli_main([*argv, "--params", *params]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
