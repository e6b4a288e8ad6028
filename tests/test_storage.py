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

from nacjax.storage import OutputExistsError, claim_output, write_text_atomic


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


def test_an_output_folder_is_claimed_once_per_configuration(tmp_path):
    out = tmp_path / "run"
    settings = {"seed": 0, "train_config": {"learning_rate": 1e-3, "epochs": 5}}
    claim_output(out, settings, finished="report.json", what="training")
    assert json.loads((out / "run.json").read_text()) == settings
    # the same settings resume; others are refused with the fields that differ
    claim_output(out, settings, finished="report.json", what="training", resume=True)
    other = {"seed": 1, "train_config": {"learning_rate": 3e-3, "epochs": 5}}
    with pytest.raises(OutputExistsError) as err:
        claim_output(out, other, finished="report.json", what="training", resume=True)
    assert "seed: 0 -> 1" in str(err.value)
    assert "train_config.learning_rate: 0.001 -> 0.003" in str(err.value)
    assert "epochs" not in str(err.value)
    # a finished run needs force, and force is not resume
    (out / "report.json").write_text("{}")
    with pytest.raises(OutputExistsError, match="holds a finished training"):
        claim_output(out, settings, finished="report.json", what="training")
    claim_output(out, other, finished="report.json", what="training", force=True)
    with pytest.raises(OutputExistsError, match="not both"):
        claim_output(out, other, finished="report.json", what="training", force=True, resume=True)


def test_importing_nacjax_and_its_command_line_does_not_start_jax():
    code = "import sys, nacjax, nacjax.cli; print('jax' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
    code = "import nacjax; nacjax.plants.pendulum; print('ok')"  # submodules on first use
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "ok", r.stderr
