"""A program that does not fit the device: one line that names the allocation and the
settings that bound the memory, not XLA's traceback; any other runtime error as it is."""

import jax
import pytest

from nacjax import experiments, memory
from nacjax.cli import main as cli_main

OOM = "RESOURCE_EXHAUSTED: Out of memory while trying to allocate 57354362880 bytes."


def _raise(text):
    def run(*args, **kwargs):
        raise jax.errors.JaxRuntimeError(text)

    return run


def test_out_of_memory_is_one_line_with_what_to_set(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(experiments, "run_experiment", _raise(OOM))
    assert cli_main(["experiment", "baxter-exp2", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("nacjax experiment: error:")
    assert "53.42 GiB" in err and memory.BOUNDED in err and "--chunk" in err


def test_another_runtime_error_is_not_taken_for_it(monkeypatch, tmp_path):
    monkeypatch.setattr(experiments, "run_experiment", _raise("INTERNAL: something else"))
    with pytest.raises(jax.errors.JaxRuntimeError, match="something else"):
        cli_main(["experiment", "baxter-exp2", "--out", str(tmp_path / "x"), "--quiet"])
    assert not memory.is_out_of_memory(ValueError(OOM))
