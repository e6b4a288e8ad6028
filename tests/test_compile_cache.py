"""The persistent compilation cache the command line turns on: where it goes, how it is
turned off, and that a second process loads what the first one wrote."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from nacjax import compile_cache

PROGRAM = """
from nacjax.compile_cache import persistent_cache_by_default
persistent_cache_by_default()
import jax, jax.numpy as jnp
hits = []
jax.monitoring.register_event_listener(
    lambda name, **_: hits.append(name) if name.endswith("cache_hits") else None
)
f = jax.jit(lambda x: jnp.sin(x) @ x)
f(jnp.ones((8, 8))).block_until_ready()
print("hits", len(hits))
"""


@pytest.fixture
def env(monkeypatch, tmp_path):
    for name in (compile_cache.OFF, compile_cache.DIR):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("NACJAX_CACHE", str(tmp_path))
    return tmp_path


def test_the_cache_goes_to_nacjax_cache_folder(env):
    assert compile_cache.persistent_cache_by_default() == env / "xla"
    assert os.environ[compile_cache.DIR] == str(env / "xla")


def test_a_folder_of_ones_own_is_kept_and_one_variable_turns_it_off(env, monkeypatch):
    monkeypatch.setenv(compile_cache.DIR, str(env / "mine"))
    assert compile_cache.persistent_cache_by_default() == env / "mine"
    monkeypatch.delenv(compile_cache.DIR)
    monkeypatch.setenv(compile_cache.OFF, "0")
    assert compile_cache.persistent_cache_by_default() is None
    assert compile_cache.DIR not in os.environ


def test_a_second_process_finds_the_first_ones_program(env):
    run_env = {**os.environ, "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    for name in (compile_cache.OFF, compile_cache.DIR):
        run_env.pop(name, None)
    first = subprocess.run([sys.executable, "-c", PROGRAM], env=run_env, capture_output=True)
    assert first.returncode == 0, first.stderr.decode()[-2000:]
    written = sorted(p.name for p in (env / "xla").iterdir())
    assert any("jit__lambda" in n for n in written), written
    assert b"hits 0" in first.stdout
    second = subprocess.run([sys.executable, "-c", PROGRAM], env=run_env, capture_output=True)
    assert second.returncode == 0, second.stderr.decode()[-2000:]
    assert b"hits 0" not in second.stdout and b"hits" in second.stdout  # read, not compiled
