"""A reference evaluated over a long horizon, against the formula in float64: XLA:CPU
(jaxlib 0.10.2) compiles ``jit(vmap)`` of baxter-exp2's multi-harmonic reference over
more than 4681 times wrongly (by up to 2.3 rad from that time on), so the library
evaluates references one time after another (``references.at_times``); this test fails
the day a path it takes gives such values."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import nacjax.experiments as ex
from nacjax import references


def _formula(ref, t):
    """``q, qd, qdd`` of a Sinusoids reference in float64 NumPy."""
    a, f, p = (np.asarray(x, np.float64) for x in (ref.amplitude, ref.frequency, ref.phase))
    w = 2 * np.pi * f
    arg = w[None] * np.asarray(t, np.float64)[:, None, None] + p[None]
    q = np.asarray(ref.offset, np.float64) + np.sum(a * np.sin(arg), -1)
    return q, np.sum(a * w * np.cos(arg), -1), -np.sum(a * w * w * np.sin(arg), -1)


def test_a_long_reference_is_evaluated_right():
    cfg = ex.get_config("baxter-exp2")
    ref = cfg.make_reference(cfg.make_plant())
    t = jnp.arange(round(cfg.run.duration_s * cfg.run.control_hz), dtype=jnp.float32) * 0.01
    assert t.size > 4681
    got = jax.jit(lambda ts: references.at_times(ref, ts))(t)
    for x, want in zip((got.q, got.qd, got.qdd), _formula(ref, t), strict=True):
        # float32 arguments of up to 2π·0.25·125 rad: about 1e-5 of rounding
        np.testing.assert_allclose(np.asarray(x), want, atol=2e-4)
    # the whole-horizon paths: the real-time runner's references
    from nacjax.realtime.runner import references as runner_references

    q, qd, qdd = runner_references(ref, t.size, 0.01)
    np.testing.assert_array_equal(q, np.asarray(got.q))
