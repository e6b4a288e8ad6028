"""Canary: the XLA:CPU fusion-emitter workaround must keep MJX kinematics fast.

Without it, jitted kinematics of the 7-link arm takes ~0.4 s per call on the CPU
(measured with jaxlib 0.10.2); with it, ~70 µs (mostly call overhead). If this fails, the flag
was retired or stopped working: see nacjax/_xla.py and DESIGN.md (Known traps).

From jaxlib 0.11 the flag no longer exists and nacjax sets nothing; the same timing then
says whether the slowdown is gone with that version (measured, not assumed).
"""

import os

import jax
import pytest

from nacjax.bench.timing import kinematics_seconds


@pytest.mark.skipif(jax.default_backend() != "cpu", reason="CPU backend only")
def test_kinematics_of_the_arm_is_fast_on_cpu(baxter):
    from nacjax import _xla

    if _xla.ENABLED:
        assert "xla_cpu_use_fusion_emitters=false" in os.environ.get("XLA_FLAGS", "")
    # only qpos goes in and body positions come out, so the time is the kinematics,
    # not the flattening of a whole mjx.Data (~0.5 ms per call on its own)
    median = kinematics_seconds(baxter, repeats=20)
    assert median < 1e-3, f"kinematics took {median * 1e6:.0f} us per call"


def test_programs_without_mjx_keep_the_fusion_emitters(monkeypatch):
    """The workaround is per program: one that may hold MJX compiles with the emitters
    off, one that holds none (the MuJoCo C path, training) with them on."""
    from nacjax import _xla

    seen = []
    monkeypatch.setattr(jax, "jit", lambda fun, **kw: seen.append(kw.get("compiler_options")))
    _xla.jit(abs)
    _xla.jit(abs, mjx=False)
    _xla.jit(mjx=False)(abs)
    expected = ({_xla.FLAG: False}, {_xla.FLAG: True}) if _xla.ENABLED else (None, None)
    assert seen == [expected[0], expected[1], expected[1]]
