"""Data collection, acceleration, split, training, checkpoints, the train command."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from models import TWO_LINK

from nacjax import checkpoint, networks, training
from nacjax.cli import main as cli_main
from nacjax.training.splits import samples


def test_spline_acceleration_matches_analytic_signal():
    dt = 0.01
    t = np.arange(500) * dt
    w = 2 * np.pi * np.array([0.3, 1.1])
    qd = np.cos(w * t[:, None])  # (T, 2)
    exact = -w * np.sin(w * t[:, None])
    spline = training.spline_acceleration(qd, dt)
    fd = training.finite_difference_acceleration(qd, dt)
    inner = slice(5, -5)
    # cubic spline: O(dt^4) in the interior; central differences: O(dt^2)
    assert np.abs(spline[inner] - exact[inner]).max() < 1e-4
    assert np.abs(fd[inner] - exact[inner]).max() < 1e-2
    assert np.abs(spline[inner] - exact[inner]).max() < np.abs(fd[inner] - exact[inner]).max() / 10


def test_excitation_stays_inside_joint_limits(baxter):
    cmd = training.sinusoid_commands(
        baxter.joint_range, 0.01, training.SinusoidExcitation(n_traj=30)
    )
    jr = np.asarray(baxter.joint_range)
    assert cmd.shape == (30, 2500, 7)
    assert np.all(cmd >= jr[:, 0] + 0.1 - 1e-6) and np.all(cmd <= jr[:, 1] - 0.1 + 1e-6)
    # different magnitudes and frequencies per trajectory
    spans = cmd.max(1) - cmd.min(1)
    assert spans.std(axis=0).min() > 0.05


def test_multisine_is_schroeder(pendulum):
    x = training.multisine_commands(pendulum.control_dt)[0, :, 0]
    assert x.shape == (6000,)
    assert np.abs(x).max() == pytest.approx(1.2, rel=1e-5)
    crest = np.abs(x).max() / np.sqrt(np.mean(x**2))
    assert crest < 2.5  # Schroeder phases keep the crest factor low (random phases: ~3-4)


@pytest.fixture(scope="module")
def small_baxter_data(baxter):
    cmd = training.sinusoid_commands(
        baxter.joint_range,
        baxter.control_dt,
        training.SinusoidExcitation(n_traj=5, n_samples=150, seed=3),
    )
    return training.collect(baxter, cmd), cmd


def test_collection_is_batched_and_deterministic(baxter, small_baxter_data):
    ds, cmd = small_baxter_data
    assert ds.q.shape == (5, 150, 7)
    ds.validate(baxter.joint_range)
    again = training.collect(baxter, cmd)
    for name in ("q", "qd", "qdd", "theta_m"):
        np.testing.assert_array_equal(getattr(ds, name), getattr(again, name))
    # trajectories do not interact: other commands beside trajectory 2 leave it as it was
    # (same batch shape, so the compiled program is shared)
    other = cmd.copy()
    other[[0, 1, 3, 4]] = cmd[[4, 3, 1, 0]] * 0.5
    beside = training.collect(baxter, other)
    assert not np.allclose(beside.q[0], ds.q[0])
    np.testing.assert_allclose(beside.q[2], ds.q[2], atol=1e-6)


def test_split_by_trajectory(small_baxter_data):
    ds, _ = small_baxter_data
    train, test = training.split(ds, 0.2, seed=0)
    tr, te = {s[0] for s in train}, {s[0] for s in test}
    assert tr.isdisjoint(te) and tr | te == set(range(5))
    assert len(te) == 1
    assert training.split(ds, 0.2, seed=0) == (train, test)
    assert training.split(ds, 0.2, seed=1) != (train, test)


def test_single_trajectory_is_split_in_time():
    ds = training.Dataset(
        *(np.zeros((1, 100, 1), np.float32) for _ in range(4)), dt=0.01, config={}
    )
    train, test = training.split(ds, 0.2, seed=0)
    assert train == [(0, 0, 80)] and test == [(0, 80, 100)]


def test_training_is_deterministic_and_learns(small_baxter_data):
    ds, _ = small_baxter_data
    net = networks.RegressorNetwork(
        networks.NetworkConfig(n_joints=7, width=32, conv_width=16, n_features=24)
    )
    cfg = training.TrainConfig(epochs=3, batch_size=64, seed=1)
    a = training.train(net, ds, cfg, progress=False)
    b = training.train(net, ds, cfg, progress=False)
    for x, y in zip(
        jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params), strict=True
    ):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    hist = a.report["epoch_train_mse"]
    assert hist[-1] < hist[0]
    assert len(a.report["test"]["normalised_error_per_joint"]) == 7


def test_training_until_stable_stops_at_patience_and_keeps_the_best_epoch(small_baxter_data):
    """With ``patience``: validation trajectories apart from the training and test ones,
    a stop ``patience`` epochs after the best validation MSE (or at the cap), and the
    weights of that best epoch (their validation MSE is the smallest recorded)."""
    ds, _ = small_baxter_data
    net = networks.RegressorNetwork(
        networks.NetworkConfig(n_joints=7, width=32, conv_width=16, n_features=24)
    )
    cfg = training.TrainConfig(epochs=12, batch_size=64, seed=1, learning_rate=3e-2, patience=2)
    r = training.train(net, ds, cfg, progress=False).report
    val = r["epoch_validation_mse"]
    best = int(np.argmin(val)) + 1
    assert r["best_epoch"] == best and len(val) == r["epochs"]
    assert r["epochs"] == 12 or r["epochs"] == best + 2
    groups = [
        set(r[k]) for k in ("train_trajectories", "validation_trajectories", "test_trajectories")
    ]
    assert sum(map(len, groups)) == 5 and not set.intersection(*groups)
    # the weights kept: their validation error is the best epoch's
    res = training.train(net, ds, cfg, progress=False)
    x, y = samples(ds, [(i, 0, 150) for i in r["validation_trajectories"]])
    kept = training.evaluate(net, res.params, x, y)["mse"]
    assert kept == pytest.approx(min(val), rel=1e-4)


def test_checkpoint_round_trip_is_bit_identical(tmp_path):
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=3, n_features=16))
    params = net.init(jax.random.PRNGKey(4))
    import optax

    # an Adam state after two steps: moments and count are non-zero, so the values count
    tx = optax.adam(1e-3)
    tree = {"weights": params.regressor["weights"], "a": params.a}
    opt = tx.init(tree)
    for _ in range(2):
        grads = jax.tree_util.tree_map(lambda x: jnp.cos(x) + 0.5, tree)
        _, opt = tx.update(grads, opt, tree)
    checkpoint.save(tmp_path / "ck", net.config, params, opt, {"note": "x"})
    net2, p2, o2, cfg = checkpoint.restore(tmp_path / "ck", with_opt_state=True)
    assert net2.config == net.config and cfg["note"] == "x"
    for x, y in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(p2), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert jax.tree_util.tree_structure(o2) == jax.tree_util.tree_structure(opt)
    for x, y in zip(jax.tree_util.tree_leaves(opt), jax.tree_util.tree_leaves(o2), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert int(jax.tree_util.tree_leaves(o2)[0]) == 2  # the step count came back


def test_checkpoint_errors(tmp_path):
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=2, n_features=8))
    checkpoint.save(tmp_path / "ck", net.config, net.init(jax.random.PRNGKey(0)))
    with pytest.raises(checkpoint.CheckpointError, match="holds a network"):
        checkpoint.restore(tmp_path / "ck", expect=networks.NetworkConfig(n_joints=7))
    with pytest.raises(checkpoint.CheckpointError, match="checkpoint not found"):
        checkpoint.restore(tmp_path / "missing")
    (tmp_path / "ck" / "config.json").write_text("{not json")
    with pytest.raises(checkpoint.CheckpointError, match="corrupt"):
        checkpoint.restore(tmp_path / "ck")


def test_a_damaged_checkpoint_is_one_message_naming_the_file(tmp_path, capfd):
    """Files of ``state/`` missing or changed are found before orbax reads anything (it
    prints pages of asynchronous tracebacks for a folder with files missing); a
    checkpoint of an earlier version, without the file list, gets orbax's first line
    without the TensorStore spec."""
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=2, n_features=8))
    params = net.init(jax.random.PRNGKey(0))
    for damage, match in (("remove", "is missing"), ("overwrite", "is not the file saved")):
        ck = checkpoint.save(tmp_path / damage, net.config, params)
        data = sorted((ck / "state").glob("ocdbt.process_0/d/*"))
        assert data, "the layout orbax writes has changed"
        for f in data:
            f.unlink() if damage == "remove" else f.write_bytes(b"x" * 20)
        with pytest.raises(checkpoint.CheckpointError, match=f"state/.*{match}"):
            checkpoint.restore(ck)
    cfg_file = tmp_path / "overwrite" / "config.json"
    cfg = json.loads(cfg_file.read_text())
    del cfg["files"]
    cfg_file.write_text(json.dumps(cfg))
    with pytest.raises(checkpoint.CheckpointError, match="cannot restore") as err:
        checkpoint.restore(tmp_path / "overwrite")
    assert "TensorStore" not in str(err.value) and len(str(err.value)) < 400
    assert capfd.readouterr().err == ""


def test_checkpoint_with_wrong_shapes_inside_is_refused(tmp_path):
    small = networks.RegressorNetwork(networks.NetworkConfig(n_joints=2, n_features=8))
    checkpoint.save(tmp_path / "ck", small.config, small.init(jax.random.PRNGKey(0)))
    cfg = json.loads((tmp_path / "ck" / "config.json").read_text())
    cfg["network"]["n_features"] = 9  # config and stored arrays disagree
    (tmp_path / "ck" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(checkpoint.CheckpointError, match="cannot restore"):
        checkpoint.restore(tmp_path / "ck")


def test_interrupted_save_leaves_nothing_that_loads(tmp_path, monkeypatch):
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=2, n_features=8))
    p0 = net.init(jax.random.PRNGKey(0))
    checkpoint.save(tmp_path / "ck", net.config, p0)
    import orbax.checkpoint as ocp

    def boom(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ocp.StandardCheckpointer, "wait_until_finished", boom)
    with pytest.raises(KeyboardInterrupt):
        checkpoint.save(tmp_path / "ck", net.config, net.init(jax.random.PRNGKey(1)))
    with pytest.raises(KeyboardInterrupt):
        checkpoint.save(tmp_path / "fresh", net.config, p0)
    monkeypatch.undo()
    _, p, _ = checkpoint.restore(tmp_path / "ck")  # the old one, intact
    np.testing.assert_array_equal(np.asarray(p.a), np.asarray(p0.a))
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.restore(tmp_path / "fresh")
    assert not [x for x in tmp_path.iterdir() if x.name.startswith(".")]


@pytest.mark.parametrize("fault", ["empty", "nan", "limits"])
def test_bad_datasets_are_refused(baxter, small_baxter_data, fault):
    ds, _ = small_baxter_data
    bad = training.Dataset(
        ds.theta_m.copy(), ds.q.copy(), ds.qd.copy(), ds.qdd.copy(), ds.dt, ds.config
    )
    if fault == "empty":
        bad = training.Dataset(
            *(np.zeros((0, 10, 7), np.float32) for _ in range(4)), dt=0.01, config={}
        )
        match = "non-empty"
    elif fault == "nan":
        bad.qd[1, 5, 2] = np.nan
        match = "NaN"
    else:
        bad.q[0, :, 3] = 5.0
        match = "leaves the joint limits on joint 3"
    with pytest.raises(training.DatasetError, match=match):
        bad.validate(baxter.joint_range)


def test_dataset_file_round_trip_and_errors(tmp_path, small_baxter_data):
    ds, _ = small_baxter_data
    path = ds.save(tmp_path / "d.npz")
    back = training.Dataset.load(path)
    np.testing.assert_array_equal(back.q, ds.q)
    assert back.config == ds.config
    with pytest.raises(training.DatasetError, match="not found"):
        training.Dataset.load(tmp_path / "none.npz")
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(training.DatasetError, match="cannot read"):
        training.Dataset.load(tmp_path / "bad.npz")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "nacjax", *args], capture_output=True, text=True)


def test_train_command_end_to_end(tmp_path):
    out = tmp_path / "pend"
    r = _cli(
        "train",
        "--plant",
        "pendulum",
        "--out",
        str(out),
        "--epochs",
        "1",
        "--n-samples",
        "1200",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "test MSE" in r.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["epochs"] == 1 and report["split"].startswith("in time")
    net, params, cfg = checkpoint.restore(out / "network")
    assert net.config.n_joints == 1
    assert training.Dataset.load(out / "dataset.npz").q.shape == (1, 1200, 1)


def test_train_command_help_and_bad_input(tmp_path):
    r = _cli("train", "--help")
    assert r.returncode == 0 and "--model" in r.stdout
    bad = tmp_path / "m.xml"
    bad.write_text(
        "<mujoco><worldbody><body><joint type='hinge'/><geom size='.1' mass='1'/></body></worldbody>"
        "<actuator><motor joint='0'/></actuator></mujoco>"
    )
    r = _cli("train", "--model", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert "error:" in r.stderr and "Traceback" not in r.stderr
    r = _cli("train", "--plant", "pendulum", "--epochs", "0")
    assert r.returncode == 2 and "epochs must be an integer >= 1" in r.stderr


def test_train_command_on_a_users_own_arm(tmp_path):
    """``--model``: excitation scaled to the model's joint limits, network sized to it."""
    model = tmp_path / "two_link.xml"
    model.write_text(TWO_LINK)
    out = tmp_path / "out"
    r = _cli(
        "train",
        "--model",
        str(model),
        "--out",
        str(out),
        "--epochs",
        "1",
        "--n-traj",
        "5",
        "--n-samples",
        "200",
        "--batch-size",
        "64",
        "--position-feature",
        "--learning-rate",
        "3e-3",
        "--l2",
        "1e-5",
        "--seed",
        "7",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    net, _, cfg = checkpoint.restore(out / "network")
    assert net.config.n_joints == 2 and net.config.position_feature
    report = json.loads((out / "report.json").read_text())
    tc = report["train_config"]
    assert (tc["learning_rate"], tc["l2"], tc["seed"], tc["batch_size"], tc["epochs"]) == (
        3e-3,
        1e-5,
        7,
        64,
        1,
    )
    assert report["network_config"]["position_feature"] is True
    ds = training.Dataset.load(out / "dataset.npz")
    assert ds.theta_m.shape == (5, 200, 2)
    assert ds.theta_m[..., 0].max() <= 1.4 + 1e-6 and ds.theta_m[..., 1].min() >= -1.9 - 1e-6


def test_collect_command_then_train_on_its_data(tmp_path, capsys):
    model = tmp_path / "two_link.xml"
    model.write_text(TWO_LINK)
    data = tmp_path / "data"
    r = _cli(
        "collect",
        "--model",
        str(model),
        "--out",
        str(data),
        "--n-traj",
        "3",
        "--n-samples",
        "300",
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "3 trajectories x 300 samples" in r.stdout
    assert not (data / "collect-parts").exists()
    ds = training.Dataset.load(data / "dataset.npz")
    assert ds.theta_m.shape == (3, 300, 2)
    # the dataset says which plant it came from: no --model needed
    net = tmp_path / "net"
    train = ["train", "--data", str(data / "dataset.npz"), "--out", str(net), "--epochs", "1"]
    train += ["--batch-size", "64", "--no-progress"]
    r = _cli(*train)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (net / "network").is_dir()
    assert json.loads((net / "report.json").read_text())["plant"] == str(model)
    # a finished run is not replaced without --force (in this process: refused before
    # anything compiles)
    capsys.readouterr()
    assert cli_main(train) == 2
    err = capsys.readouterr().err
    assert "holds a finished training" in err and "--force" in err
    assert (net / "network").is_dir()
    # --resume of a run with other settings is refused, naming what differs
    (net / "report.json").unlink()
    assert cli_main([*train, "--resume", "--learning-rate", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "train_config.learning_rate: 0.001 -> 0.5" in err, err
    assert cli_main([*train, "--force"]) == 0
    assert (net / "report.json").exists()


def test_collect_records_the_state_when_each_command_is_sent(pendulum):
    """``collect`` against MuJoCo C stepping the same MJCF: sample ``k`` is the joint
    state at the start of tick ``k`` (rest at the first command for ``k = 0``), the
    command recorded is the one sent, θ̈ the spline of the recorded θ̇."""
    from reference import mujoco_c_rollout, sinusoid_commands
    from scipy.interpolate import CubicSpline

    T = 120
    cmds = np.stack(
        [
            sinusoid_commands(1, T, pendulum.control_dt, amplitude=a, seed=s)
            for a, s in ((0.4, 1), (0.2, 2))
        ]
    ).astype(np.float32)
    ds = training.collect(pendulum, cmds)
    for i in range(2):
        q_after, qd_after = mujoco_c_rollout(
            pendulum.path, cmds[i], pendulum.n_substeps, qpos0=cmds[i, 0]
        )
        q_ref = np.concatenate([cmds[i, :1], q_after[:-1]])
        qd_ref = np.concatenate([np.zeros((1, 1)), qd_after[:-1]])
        np.testing.assert_allclose(ds.q[i], q_ref, atol=2e-5)
        np.testing.assert_allclose(ds.qd[i], qd_ref, atol=5e-4)
        np.testing.assert_array_equal(ds.theta_m[i], cmds[i])
        t = np.arange(T) * pendulum.control_dt
        spline = CubicSpline(t, ds.qd[i].astype(np.float64), axis=0).derivative()(t)
        np.testing.assert_allclose(ds.qdd[i], spline, atol=1e-3 * np.abs(spline).max())
