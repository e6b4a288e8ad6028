"""Shared fixtures: plants loaded once, a persistent compilation cache for the run."""

import os
from pathlib import Path

import jax
import pytest

import nacjax  # noqa: F401  (XLA:CPU workaround before JAX starts)
from nacjax import plants

ROOT = Path(__file__).resolve().parents[1]
# the run's own cache, also for the commands the tests start (which otherwise use
# $NACJAX_CACHE/xla): a fresh clone compiles everything once
os.environ["JAX_COMPILATION_CACHE_DIR"] = str(ROOT / ".jax_cache")
jax.config.update("jax_compilation_cache_dir", str(ROOT / ".jax_cache"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


@pytest.fixture(scope="session")
def baxter():
    return plants.baxter()


@pytest.fixture(scope="session")
def pendulum():
    return plants.pendulum()


def _rollout_fn(plant):
    return nacjax.jit(lambda v, s, u: plants.rollout(plant, v, s, u))


@pytest.fixture(scope="session")
def baxter_rollout(baxter):
    """Jitted open-loop Baxter rollout ``(variation, state, commands) -> (state, meas)``."""
    return _rollout_fn(baxter)


@pytest.fixture(scope="session")
def pendulum_rollout(pendulum):
    """Jitted open-loop pendulum rollout ``(variation, state, commands) -> (state, meas)``."""
    return _rollout_fn(pendulum)
