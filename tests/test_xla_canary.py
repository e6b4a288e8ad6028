"""Canary: the XLA:CPU fusion-emitter workaround must keep MJX kinematics fast.

Without it, jitted kinematics of the 7-link arm takes ~0.4 s per call on the CPU
(measured with jaxlib 0.10.2); with it, well under 1 ms. If this fails, the flag
was retired or stopped working: see nacjax/_xla.py and DESIGN.md (Known traps).
"""

import os
import time
import warnings

import jax
import numpy as np
import pytest

import nacjax

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from mujoco import mjx


@pytest.mark.skipif(jax.default_backend() != "cpu", reason="CPU backend only")
def test_kinematics_of_the_arm_is_fast_on_cpu(baxter):
    assert "xla_cpu_use_fusion_emitters=false" in os.environ.get("XLA_FLAGS", "")
    model = baxter.model
    data = mjx.make_data(model)
    fn = nacjax.jit(lambda d: mjx.kinematics(model, d))
    jax.block_until_ready(fn(data))
    times = []
    for _ in range(20):
        t = time.perf_counter()
        jax.block_until_ready(fn(data))
        times.append(time.perf_counter() - t)
    assert np.median(times) < 1e-3, f"kinematics took {np.median(times) * 1e6:.0f} us per call"
