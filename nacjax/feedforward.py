"""A network's feedforward error: how far its command is from the exact model's.

Along a reference the command a model must supply is ``θ_m*(t)`` of the exact model
(:mod:`nacjax.networks.exact`) at ``(θ̇_d, θ_d, θ̇_d, θ̈_d)``. What it must supply *beyond*
``θ_d`` is the correction ``θ_m* − θ_d``; a network's error is in those units:

    error_i = RMS_t (Y(θ̇_d, θ_d, θ̇_d, θ̈_d) a − θ_m*)_i,
    needed_i = RMS_t (θ_m* − θ_d)_i,        ratio_i = error_i / needed_i.

A ratio of 1 is a network no better than ``θ_d`` alone (no feedforward at all); the
controller can beat PD by the feedforward only where the ratio is well below 1. The
error is taken along the reference (the desired-compensation inputs), where it does not
depend on the closed loop.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla
from nacjax.networks.exact import exact_model


def feedforward_error(
    plant,
    network,
    params,
    references,
    duration_s: float,
    rate_hz: float,
    start_s: float = 0.0,
    payload_kg: float = 0.0,
    per_reference: bool = False,
):
    """Per reference of ``references`` (a list of :class:`~nacjax.references.Sinusoids`),
    per joint: ``error``, ``needed`` (RMS, rad) and ``ratio``, as lists ``(refs, n)``,
    over ``duration_s`` from ``start_s`` at ``rate_hz``, against the exact model with
    ``payload_kg``. ``per_reference``: ``params`` has a leading axis, one per reference
    (a network that learned along each)."""
    exact, _ = exact_model(plant, payload_kg)
    t = start_s + jnp.arange(round(duration_s * rate_hz), dtype=jnp.float32) / rate_hz
    refs = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *references)

    def along(ref, p, ti):
        r = ref(ti)
        net = network.apply(p, r.qd, r.q, r.qd, r.qdd)
        return net - (star := exact.command(r.qd, r.q, r.qd, r.qdd)), star - r.q

    over_time = jax.vmap(along, in_axes=(None, None, 0))
    run = _xla.jit(jax.vmap(over_time, in_axes=(0, 0 if per_reference else None, None)))
    diff, needed = (np.asarray(x, np.float64) for x in run(refs, params, t))
    error = np.sqrt(np.mean(diff**2, axis=1))
    needed = np.sqrt(np.mean(needed**2, axis=1))
    return {"error": error.tolist(), "needed": needed.tolist(), "ratio": (error / needed).tolist()}
