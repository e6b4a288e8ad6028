"""Output files and folders: the mode a plain ``open`` gives, a finished run never
replaced without ``force``, ``resume`` never mixing two configurations; and
``import nacjax`` (what the command line starts with) does not start JAX."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys

import pytest

from nacjax import runs
from nacjax.storage import write_text_atomic


def test_written_files_get_the_mode_of_a_plain_open(tmp_path):
    mask = os.umask(0o022)
    try:
        p = write_text_atomic(tmp_path / "a.json", "{}")
        with open(tmp_path / "b.json", "w") as f:
            f.write("{}")
    finally:
        os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE((tmp_path / "b.json").stat().st_mode)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644


def _start(out, settings, **kw):
    return runs.start(
        out, settings, what="training", finished="report.json", partial=("parts",), **kw
    )


def test_an_output_folder_is_claimed_once_per_configuration(tmp_path):
    out = tmp_path / "run"
    settings = {"seed": 0, "train_config": {"learning_rate": 1e-3, "epochs": 5}}
    _start(out, settings)
    assert json.loads((out / "run.json").read_text()) == settings
    # the same settings resume; others are refused with the fields that differ
    _start(out, settings, resume=True)
    other = {"seed": 1, "train_config": {"learning_rate": 3e-3, "epochs": 5}}
    with pytest.raises(runs.OutputExistsError) as err:
        _start(out, other, resume=True)
    assert "seed: 0 -> 1" in str(err.value)
    assert "train_config.learning_rate: 0.001 -> 0.003" in str(err.value)
    assert "epochs" not in str(err.value)
    # an interrupted run's partial files: the same run needs --resume, another is refused
    (out / "parts").mkdir()
    (out / "parts" / "chunk-0").write_text("{}")
    with pytest.raises(runs.OutputExistsError, match="unfinished training.*--resume"):
        _start(out, settings)
    with pytest.raises(runs.OutputExistsError, match="another training.*seed: 0 -> 1"):
        _start(out, other)
    # a finished run needs force (resume finishes what is missing), and force is not resume
    (out / "report.json").write_text("{}")
    with pytest.raises(runs.OutputExistsError, match="holds a finished training"):
        _start(out, settings)
    _start(out, settings, resume=True)
    run = _start(out, other, force=True)
    assert not (out / "report.json").exists() and not (out / "parts").exists()
    with pytest.raises(runs.OutputExistsError, match="not both"):
        _start(out, other, force=True, resume=True)
    # the finished file is stamped with where, when and how long
    report = run.finish("report.json", {"loss": 1.0})
    assert json.loads((out / "report.json").read_text()) == report
    assert {"wall_s", "date", "device", "machine", "jax"} <= set(report) and report["loss"] == 1.0


def test_importing_nacjax_and_its_command_line_does_not_start_jax():
    code = "import sys, nacjax, nacjax.cli; print('jax' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
    code = "import nacjax; nacjax.plants.pendulum; print('ok')"  # submodules on first use
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "ok", r.stderr


def test_a_refusal_names_a_few_differences_and_counts_the_rest(tmp_path):
    old = {f"field_{i:02d}": i for i in range(20)}
    new = {f"field_{i:02d}": i + 1 for i in range(20)}
    runs.start(tmp_path, old, what="run", finished="done.json")
    (tmp_path / "done.json").write_text("{}")
    with pytest.raises(runs.OutputExistsError) as err:
        runs.start(tmp_path, new, what="run", finished="done.json")
    text = str(err.value)
    assert "field_00: 0 -> 1" in text and "field_05: 5 -> 6" in text
    assert "field_06" not in text and "and 14 more" in text


def test_a_run_recorded_before_a_setting_existed_resumes_at_its_default(tmp_path, capsys):
    """A setting added since a run was recorded is taken as its default; set otherwise,
    the run is another configuration and is refused."""
    out = tmp_path / "run"
    _start(out, {"config": {"update": {"steps": 3}}})
    (out / "parts").mkdir()
    (out / "parts" / "chunk-0").write_text("{}")
    now = {"config": {"update": {"steps": 3, "slope_tolerance": 0.0}}}
    defaults = {"config": {"update": {"steps": 1, "slope_tolerance": 0.0}}}
    _start(out, now, resume=True, defaults=defaults)
    assert "before config.update.slope_tolerance" in capsys.readouterr().err
    assert json.loads((out / "run.json").read_text()) == now
    (out / "run.json").write_text(json.dumps({"config": {"update": {"steps": 3}}}))
    other = {"config": {"update": {"steps": 3, "slope_tolerance": 0.1}}}
    with pytest.raises(runs.OutputExistsError, match="slope_tolerance: None -> 0.1"):
        _start(out, other, resume=True, defaults=defaults)
