"""Sweeps: grid checks, one program for the grid, sharded and multi-process runs
equal to the single-device run, resume after an interruption."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sweep_cases import BASE, GRID

from nacjax import experiments as ex
from nacjax import progress
from nacjax.sweep import SweepError, load_grid, run_sweep

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep1")
    summary = run_sweep(
        "pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, progress=False
    )
    return out, summary, json.loads((out / "results.json").read_text())


def _rows(out: Path):
    return json.loads((out / "results.json").read_text())["rows"]


def _same_rows(a, b):
    """Equal rows; floats to float32 rounding (another device split reorders sums)."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            if isinstance(ra[k], float) or isinstance(ra[k], list):
                np.testing.assert_allclose(ra[k], rb[k], rtol=1e-5, err_msg=k)
            else:
                assert ra[k] == rb[k], k


@pytest.mark.parametrize(
    "grid,match",
    [
        ({"bogus": [1]}, "not a field"),
        ({"slow_period_s": []}, "no values"),
        ({}, "JSON object"),
        ({"slow_period_s": [0.3]}, "multiple of block_s"),
    ],
)
def test_bad_grids_are_refused(grid, match, tmp_path):
    with pytest.raises(SweepError, match=match):
        run_sweep("pendulum-friction", grid, tmp_path / "o", base_overrides=BASE, progress=False)


def test_grid_file_errors(tmp_path):
    bad = tmp_path / "g.json"
    bad.write_text("{nope")
    with pytest.raises(SweepError, match="not valid JSON"):
        load_grid(bad, "baxter-exp2")
    with pytest.raises(SweepError, match="not found"):
        load_grid(tmp_path / "missing.json", "baxter-exp2")
    with pytest.raises(SweepError, match="no online learning"):
        load_grid({"seed": [0]}, "baxter-exp1")


def test_the_grid_runs_as_one_program_and_writes_its_files(single):
    out, summary, results = single
    assert summary["n_points"] == 8 and summary["n_compilations"] == 1
    assert summary["n_diverged"] == 0 and summary["wall_s"] > 0
    assert set(summary["best"]) >= {"slow_period_s", "seed", "amplitude", "frobenius"}
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) == 9 and lines[0].startswith("slow_period_s,seed,amplitude,ratio")
    assert (out / "error_vs_ratio.png").stat().st_size > 0
    assert any(p.name.startswith("heatmap_") for p in out.iterdir())
    # the period is a batch axis: 0.5 s gives updates at 1.5.. (first = collect + period)
    rows = results["rows"]
    assert {r["slow_period_s"]: r["n_updates"] for r in rows} == {0.5: 5, 1.0: 2}
    assert sum(r["n_accepted"] for r in rows) > 0


def test_a_sweep_point_equals_the_same_config_run_on_its_own(single):
    """The block sums of the sweep give the windowed norms of the full per-tick log."""
    _, _, results = single
    row = results["rows"][5]
    point = {k: row[k] for k in GRID}
    cfg = ex.get_config("pendulum-friction", BASE)
    from nacjax.sweep import point_config

    cfg = point_config(cfg, point)
    with progress.quiet():
        _, _, _, windows, systems, _, _ = ex.run_two_systems(cfg)
    assert windows == results["windows"]
    np.testing.assert_allclose(row["frobenius"], systems["I"]["frobenius"], rtol=1e-5)


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _worker(out, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, str(HERE / "sweep_worker.py"), str(out), *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _check(proc, timeout=600):
    out, _ = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, out[-3000:]


def test_two_host_devices_give_the_single_device_results(single, tmp_path):
    _check(_worker(tmp_path / "d2", "--devices", "2"))
    summary = json.loads((tmp_path / "d2" / "summary.json").read_text())
    assert summary["devices"] == 2
    assert (tmp_path / "d2" / "heatmap_slow_period_s_amplitude.png").stat().st_size > 0
    _same_rows(_rows(tmp_path / "d2"), single[2]["rows"])


def test_two_processes_under_jax_distributed_give_the_single_device_results(single, tmp_path):
    port = str(_free_port())
    procs = [
        _worker(tmp_path / "mp", "--process-id", str(p), "--num-processes", "2", "--port", port)
        for p in (0, 1)
    ]
    for p in procs:
        _check(p)
    summary = json.loads((tmp_path / "mp" / "summary.json").read_text())
    assert summary["processes"] == 2
    _same_rows(_rows(tmp_path / "mp"), single[2]["rows"])


def test_resume_reruns_only_missing_chunks_and_refuses_clashes(single, tmp_path):
    out = tmp_path / "r"
    run_sweep("pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, progress=False)
    chunks = sorted((out / "chunks").iterdir())
    assert len(chunks) == 2
    chunks[1].unlink()  # as if the run had been killed before its second chunk
    (out / "summary.json").unlink()
    with pytest.raises(ValueError, match="unfinished sweep.*--resume"):
        run_sweep("pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, progress=False)
    s = run_sweep(
        "pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, resume=True, progress=False
    )
    assert s["chunks_run"] == 1
    assert _rows(out) == single[2]["rows"]
    # a half-written chunk file is not taken as valid
    chunks[0].write_text('{"fingerprint": "x", "rows": [')
    s = run_sweep(
        "pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, resume=True, progress=False
    )
    assert s["chunks_run"] == 1 and _rows(out) == single[2]["rows"]
    # another sweep into the same folder is refused; so is a folder in use
    with pytest.raises(ValueError, match="another sweep"):
        run_sweep("pendulum-friction", {"seed": [0]}, out, base_overrides=BASE, progress=False)
    (out / ".lock").write_text(str(os.getpid()))  # a sweep that is still running
    with pytest.raises(SweepError, match="in use"):
        run_sweep("pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, resume=True)
    # a lock left by a sweep that was killed (its process is gone) is taken over
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / ".lock").write_text(str(gone.pid))
    s = run_sweep(
        "pendulum-friction", GRID, out, chunk=4, base_overrides=BASE, resume=True, progress=False
    )
    assert s["chunks_run"] == 0 and not (out / ".lock").exists()


def test_unstable_gain_sets_are_marked_and_spoil_nothing(tmp_path):
    """A huge adaptation gain (P = 1e6) drives the error past the divergence bound:
    exactly those rows are marked diverged, and the other rows equal a sweep
    without them."""
    base = {**BASE, "divergence_bound": 1.0}
    mixed = {"P": [0.01, 1e6], "seed": [0, 1]}
    clean = {"P": [0.01], "seed": [0, 1]}
    s1 = run_sweep(
        "pendulum-friction", mixed, tmp_path / "m", chunk=4, base_overrides=base, progress=False
    )
    s2 = run_sweep(
        "pendulum-friction", clean, tmp_path / "c", chunk=4, base_overrides=base, progress=False
    )
    rows = _rows(tmp_path / "m")
    assert [r["diverged"] for r in rows] == [r["P"] == 1e6 for r in rows]
    assert s1["n_diverged"] == 2 and s2["n_diverged"] == 0
    stable = [r for r in rows if r["P"] == 0.01]
    assert stable == _rows(tmp_path / "c")
    assert s1["best"]["P"] == 0.01
    # a sweep along one axis draws the error along it; the summary says what columns mean
    assert (tmp_path / "c" / "error_vs_seed.png").stat().st_size > 0
    assert "control ticks" in s2["columns"]["ratio"]
