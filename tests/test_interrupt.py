"""Nothing lost: ``nacjax train`` (collection, then training) and ``nacjax sweep`` killed
with SIGKILL, interrupted with SIGINT, then run again with ``--resume``,
end with the same files as an uninterrupted run, bit for bit.
(SIGTERM takes the same stop path: ``tests/test_stopping.py``.)

Every command runs in its own process, as a user would run it; the processes share
the test suite's compilation cache, so only the first compiles.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from models import TWO_LINK
from sweep_cases import BASE

from nacjax import checkpoint, networks, training

ROOT = Path(__file__).resolve().parents[1]
ENV = {
    **os.environ,
    "JAX_COMPILATION_CACHE_DIR": str(ROOT / ".jax_cache"),
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0.5",
    "PYTHONUNBUFFERED": "1",
}


# A shell that starts the tests in the background passes SIGINT on as ignored, and
# Python then never raises KeyboardInterrupt: the child restores Python's handler
# before it runs the command line.
_MAIN = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv = ['nacjax', *sys.argv[1:]]; runpy.run_module('nacjax', run_name='__main__')"
)


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _MAIN, *args],
        env=ENV,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _run(*args) -> subprocess.CompletedProcess:
    p = _start(*args)
    out, err = p.communicate(timeout=600)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def _interrupt_when(proc: subprocess.Popen, ready, sig, timeout=300.0) -> str:
    """Send ``sig`` to ``proc`` as soon as ``ready()`` holds; its stderr."""
    t0 = time.monotonic()
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"finished before it could be interrupted:\n{proc.stderr.read()[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("the condition to interrupt never came")
        time.sleep(0.02)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return err


# ---- training (with its data collection) ---------------------------------------------
@pytest.fixture(scope="module")
def two_link(tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "two_link.xml"
    path.write_text(TWO_LINK)
    return path


def _train_args(model, out):
    # 16 trajectories: two collection chunks of 8; 8 epochs of about 0.2 s
    return (
        "train",
        "--model",
        str(model),
        "--out",
        str(out),
        "--n-traj",
        "16",
        "--n-samples",
        "1000",
        "--epochs",
        "8",
        "--no-progress",
    )


def _network_leaves(out: Path):
    _, params, _ = checkpoint.restore(out / "network")
    import jax

    return [np.asarray(x) for x in jax.tree_util.tree_leaves(params)]


def test_train_killed_in_collection_and_interrupted_in_training_resumes_to_the_same_result(
    two_link, tmp_path
):
    ref, run = tmp_path / "ref", tmp_path / "run"
    r = _run(*_train_args(two_link, ref))
    assert r.returncode == 0, r.stderr[-2000:]

    # SIGKILL during collection, once the first chunk is saved
    parts = run / "collect-parts"
    p = _start(*_train_args(two_link, run))
    _interrupt_when(p, lambda: (parts / "part-0000.npz").exists(), signal.SIGKILL)
    assert p.returncode == -signal.SIGKILL
    assert not (run / "dataset.npz").exists() and not (run / "report.json").exists()
    # the same command without --resume refuses to overwrite the unfinished run
    r = _run(*_train_args(two_link, run))
    assert r.returncode == 2 and "--resume" in r.stderr and "Traceback" not in r.stderr

    # --resume; SIGINT during training, once an epoch's state is saved
    p = _start(*_train_args(two_link, run), "--resume")
    err = _interrupt_when(p, lambda: (run / "train-state.npz").exists(), signal.SIGINT)
    assert p.returncode == 130 and "--resume" in err and "Traceback" not in err
    assert "chunks were already saved" in err  # the killed run's chunks were not run again
    assert (run / "dataset.npz").exists() and not (run / "report.json").exists()
    assert not parts.exists()  # the finished data set replaced its chunks

    # --resume again: finishes, with the uninterrupted run's files
    r = _run(*_train_args(two_link, run), "--resume")
    assert r.returncode == 0, r.stderr[-2000:]
    a, b = training.Dataset.load(ref / "dataset.npz"), training.Dataset.load(run / "dataset.npz")
    for field in ("theta_m", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    for x, y in zip(_network_leaves(ref), _network_leaves(run), strict=True):
        np.testing.assert_array_equal(x, y)
    rep_a = json.loads((ref / "report.json").read_text())
    rep_b = json.loads((run / "report.json").read_text())
    assert rep_a["epoch_train_mse"] == rep_b["epoch_train_mse"]
    assert rep_a["test"] == rep_b["test"]
    assert rep_a["resumed_from_epoch"] == 0 < rep_b["resumed_from_epoch"] < 8
    assert not (run / "train-state.npz").exists()


def test_a_damaged_training_state_is_not_taken_as_valid(tmp_path, capsys):
    """A state file cut short, or one from another run, is ignored, and said so:
    training starts over and ends as a fresh run does."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, (2, 300, 1)).astype(np.float32)
    ds = training.Dataset(theta_m=q * 1.1, q=q, qd=q * 0.5, qdd=q * 0.1, dt=0.01, config={})
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=1, width=16, conv_width=8))
    cfg = training.TrainConfig(epochs=3, batch_size=64)
    fresh = training.train(net, ds, cfg, progress=False)
    state = tmp_path / "train-state.npz"
    first = training.train(net, ds, cfg, progress=False, state_path=state)
    assert first.report["resumed_from_epoch"] == 0 and state.exists()
    for damage in (state.read_bytes()[:100], b"not a zip file"):
        state.write_bytes(damage)
        capsys.readouterr()
        again = training.train(net, ds, cfg, progress=False, state_path=state)
        assert again.report["resumed_from_epoch"] == 0
        assert again.report["epoch_train_mse"] == fresh.report["epoch_train_mse"]
        assert f"{state} cannot be read" in capsys.readouterr().err
    # a state of another run (another seed) is not continued from
    other = dataclasses.replace(cfg, seed=1)
    training.train(net, ds, other, progress=False, state_path=state)
    capsys.readouterr()
    again = training.train(net, ds, cfg, progress=False, state_path=state)
    assert again.report["resumed_from_epoch"] == 0
    assert f"{state} is of another run" in capsys.readouterr().err


# ---- sweeps ---------------------------------------------------------------------------
SWEEP_GRID = {"slow_period_s": [0.5, 1.0, 1.5, 2.0], "seed": [0, 1]}


def _sweep_args(grid: Path, out: Path):
    sets = [a for k, v in BASE.items() for a in ("--set", f"{k}={v}")]
    return (
        "sweep",
        "--scenario",
        "pendulum-friction",
        "--grid",
        str(grid),
        "--out",
        str(out),
        "--chunk",
        "1",
        "--no-progress",
        *sets,
    )


def _chunks(out: Path) -> int:
    d = out / "chunks"
    return len(list(d.glob("*.json"))) if d.exists() else 0


def test_sweep_interrupted_and_killed_resumes_to_the_same_rows(tmp_path):
    grid = tmp_path / "grid.json"
    grid.write_text(json.dumps(SWEEP_GRID))
    ref, run = tmp_path / "ref", tmp_path / "run"
    r = _run(*_sweep_args(grid, ref))
    assert r.returncode == 0, r.stderr[-2000:]

    p = _start(*_sweep_args(grid, run))
    err = _interrupt_when(p, lambda: _chunks(run) >= 1, signal.SIGINT)
    assert p.returncode == 130 and "--resume" in err and "Traceback" not in err
    assert not (run / ".lock").exists() and not (run / "results.json").exists()

    p = _start(*_sweep_args(grid, run), "--resume")
    done = _chunks(run)
    _interrupt_when(p, lambda: _chunks(run) > done, signal.SIGKILL)
    assert (run / ".lock").exists()  # left behind by the killed sweep
    left = len(SWEEP_GRID["slow_period_s"]) * len(SWEEP_GRID["seed"]) - _chunks(run)
    assert left > 0

    r = _run(*_sweep_args(grid, run), "--resume")
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["chunks_run"] == left
    rows = json.loads((run / "results.json").read_text())["rows"]
    assert rows == json.loads((ref / "results.json").read_text())["rows"]
