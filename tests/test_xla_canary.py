"""Canary: the XLA:CPU fusion-emitter workaround must keep MJX kinematics fast.

Without it, jitted kinematics of the 7-link arm takes ~0.4 s per call on the CPU
(measured with jaxlib 0.10.2); with it, ~70 µs (mostly call overhead). If this fails, the flag
was retired or stopped working: see nacjax/_xla.py and DESIGN.md (Known traps).

From jaxlib 0.11 the flag no longer exists and nacjax sets nothing; the same timing then
says whether the slowdown is gone with that version (measured, not assumed).
"""

import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import nacjax
from nacjax._mjx import mjx


@pytest.mark.skipif(jax.default_backend() != "cpu", reason="CPU backend only")
def test_kinematics_of_the_arm_is_fast_on_cpu(baxter):
    from nacjax import _xla

    if _xla.ENABLED:
        assert "xla_cpu_use_fusion_emitters=false" in os.environ.get("XLA_FLAGS", "")
    model = baxter.model
    data = mjx.make_data(model)
    # only qpos goes in and body positions come out, so the time is the kinematics,
    # not the flattening of a whole mjx.Data (~0.5 ms per call on its own)
    fn = nacjax.jit(lambda q: mjx.kinematics(model, data.replace(qpos=q)).xpos)
    q = jnp.full(7, 0.1)
    jax.block_until_ready(fn(q))
    times = []
    for _ in range(20):
        t = time.perf_counter()
        jax.block_until_ready(fn(q))
        times.append(time.perf_counter() - t)
    assert np.median(times) < 1e-3, f"kinematics took {np.median(times) * 1e6:.0f} us per call"
