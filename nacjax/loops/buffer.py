"""The slow loop's data buffer: the last samples of ``(θ_m, θ, θ̇)``, recorded at the
control rate while data collection is on, and the chronological training samples
``(θ̇, θ, θ̇, θ̈) -> θ_m`` the slow update fits (``θ̈`` from the spline of
:func:`nacjax.acceleration.spline_acceleration_jax`, non-causal as in the paper).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax.acceleration import spline_acceleration_jax


@struct.dataclass
class Buffer:
    """Ring buffer of the last ``capacity`` samples; arrays ``(capacity, n)``.

    ``count`` is the number of samples written so far (int32); slot ``count % capacity``
    is written next.
    """

    theta_m: jnp.ndarray
    q: jnp.ndarray
    qd: jnp.ndarray
    count: jnp.ndarray

    @property
    def capacity(self) -> int:
        return self.q.shape[0]


def _slot(buf: Buffer):
    """The slot the next sample goes to (the oldest once the buffer is full)."""
    return buf.count % buf.capacity


def _check_capacity(capacity: int) -> None:
    if capacity < 8:
        raise ValueError(f"buffer capacity must be >= 8 samples, got {capacity}")


def buffer_init(capacity: int, n: int) -> Buffer:
    _check_capacity(capacity)
    z = jnp.zeros((capacity, n), jnp.float32)
    return Buffer(theta_m=z, q=z, qd=z, count=jnp.int32(0))


def buffer_push(buf: Buffer, theta_m, q, qd, active) -> Buffer:
    """Write one sample where ``active`` (traced bool); otherwise return ``buf`` unchanged."""
    i = _slot(buf)

    def put(a, x):
        return a.at[i].set(jnp.where(active, x, a[i]))

    return Buffer(
        theta_m=put(buf.theta_m, theta_m),
        q=put(buf.q, q),
        qd=put(buf.qd, qd),
        count=buf.count + jnp.where(active, 1, 0).astype(jnp.int32),
    )


def host_buffer(capacity: int, n: int) -> Buffer:
    """An empty :class:`Buffer` of NumPy arrays, for a loop on the host (a robot's clock),
    filled in place by :func:`host_buffer_push`."""
    _check_capacity(capacity)
    z = [np.zeros((capacity, n), np.float32) for _ in range(3)]
    return Buffer(theta_m=z[0], q=z[1], qd=z[2], count=np.int32(0))


def host_buffer_push(buf: Buffer, theta_m, q, qd) -> Buffer:
    """:func:`buffer_push` of one sample on a :func:`host_buffer`: the arrays written in
    place (no copy per tick), the count advanced."""
    i = int(_slot(buf))
    buf.theta_m[i], buf.q[i], buf.qd[i] = theta_m, q, qd
    return buf.replace(count=np.int32(buf.count + 1))


def buffer_copy(buf: Buffer) -> Buffer:
    """A copy of a :func:`host_buffer` that later pushes leave as it is."""
    return Buffer(
        theta_m=buf.theta_m.copy(), q=buf.q.copy(), qd=buf.qd.copy(), count=np.int32(buf.count)
    )


def buffer_ordered(buf: Buffer):
    """``(theta_m, q, qd, valid)`` oldest first; ``valid`` ``(capacity,)`` marks written slots."""
    cap = buf.capacity
    start = jnp.where(buf.count >= cap, buf.count % cap, 0)
    idx = (start + jnp.arange(cap)) % cap
    valid = jnp.arange(cap) < jnp.minimum(buf.count, cap)
    return buf.theta_m[idx], buf.q[idx], buf.qd[idx], valid


def buffer_samples(buf: Buffer, dt: float, edge: int):
    """Chronological inputs ``(C, 4, n)``, targets ``(C, n)`` and a mask of usable samples.

    ``θ̈`` is the derivative of the natural spline through the written samples
    alone (a partly filled buffer ends at its last sample, not at the empty slots);
    ``edge`` samples at each end of that window are not usable.
    """
    theta_m, q, qd, valid = buffer_ordered(buf)
    n_valid = jnp.minimum(buf.count, buf.capacity)
    qdd = spline_acceleration_jax(qd, dt, n_valid)
    i = jnp.arange(buf.capacity)
    usable = valid & (i >= edge) & (i < n_valid - edge)
    x = jnp.stack([qd, q, qd, qdd], axis=1)
    return x, theta_m, usable
