"""Online regressor learning on the slow time scale (paper: "Online Backpropagation").

Three pure pieces, all usable inside a jitted loop:

* a fixed-capacity ring :class:`Buffer` of ``(θ_m, θ, θ̇)`` recorded at the
  control rate while data collection is on (:func:`buffer_push`);
* :func:`spline_acceleration_jax`: ``θ̈`` at the samples as the derivative of the
  natural cubic spline through ``θ̇`` (a tridiagonal solve: non-causal, as the
  paper's spline, but in JAX);
* :func:`slow_update`: a few Adam steps on the regressor's internal weights with
  the output layer ``a`` frozen, minimising the MSE of ``θ_m = Y(θ̇, θ, θ̇, θ̈) a``
  on the buffer plus a pull toward the pre-update weights and/or L2.

A non-finite result, or one that fits the buffer worse than before, is rejected:
the previous weights are kept.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax
from flax import struct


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


def buffer_init(capacity: int, n: int) -> Buffer:
    if capacity < 8:
        raise ValueError(f"buffer capacity must be >= 8 samples, got {capacity}")
    z = jnp.zeros((capacity, n), jnp.float32)
    return Buffer(theta_m=z, q=z, qd=z, count=jnp.int32(0))


def buffer_push(buf: Buffer, theta_m, q, qd, active) -> Buffer:
    """Write one sample where ``active`` (traced bool); otherwise return ``buf`` unchanged."""
    i = buf.count % buf.capacity

    def put(a, x):
        return a.at[i].set(jnp.where(active, x, a[i]))

    return Buffer(
        theta_m=put(buf.theta_m, theta_m),
        q=put(buf.q, q),
        qd=put(buf.qd, qd),
        count=buf.count + jnp.where(active, 1, 0).astype(jnp.int32),
    )


def buffer_ordered(buf: Buffer):
    """``(theta_m, q, qd, valid)`` oldest first; ``valid`` ``(capacity,)`` marks written slots."""
    cap = buf.capacity
    start = jnp.where(buf.count >= cap, buf.count % cap, 0)
    idx = (start + jnp.arange(cap)) % cap
    valid = jnp.arange(cap) < jnp.minimum(buf.count, cap)
    return buf.theta_m[idx], buf.q[idx], buf.qd[idx], valid


def spline_acceleration_jax(qd, dt: float, n_valid=None):
    """Derivative at the knots of the natural cubic spline through ``qd`` ``(T, n)``.

    The knot slopes ``m`` of a cubic spline with spacing ``h`` solve
    ``m_{i-1} + 4 m_i + m_{i+1} = 3 (y_{i+1} − y_{i-1}) / h`` inside and
    ``2 m_0 + m_1 = 3 (y_1 − y_0) / h`` (and mirrored) at natural ends.

    Args:
      qd: ``(T, n)`` samples.
      dt: their spacing, s.
      n_valid: (traced int) only the first ``n_valid`` rows are data: the spline
        runs through them alone, with its natural end at row ``n_valid − 1``, and
        the rows after it are 0. ``None``: all ``T`` rows.
    """
    T = qd.shape[0]
    last = jnp.int32(T - 1) if n_valid is None else jnp.asarray(n_valid, jnp.int32) - 1
    i = jnp.arange(T)
    y_prev = jnp.concatenate([qd[:1], qd[:-1]])
    y_next = jnp.concatenate([qd[1:], qd[-1:]])
    col = lambda c: c[:, None]  # noqa: E731
    rhs = jnp.where(
        col(i == 0),
        3 * (y_next - qd) / dt,
        jnp.where(col(i == last), 3 * (qd - y_prev) / dt, 3 * (y_next - y_prev) / dt),
    )
    rhs = jnp.where(col(i <= last), rhs, 0.0)
    ends = (i == 0) | (i == last)
    d = jnp.where(i > last, 1.0, jnp.where(ends, 2.0, 4.0))
    dl = jnp.where((i == 0) | (i > last), 0.0, 1.0)
    du = jnp.where(i >= last, 0.0, 1.0)
    return jax.lax.linalg.tridiagonal_solve(dl, d, du, rhs)


@dataclasses.dataclass(frozen=True)
class SlowUpdateConfig:
    """One slow regressor update.

    Attributes:
      steps: Adam steps per update.
      batch_size: samples per step, drawn from the valid part of the buffer.
      learning_rate: Adam step size.
      prox: weight of ``‖w − w_before‖²`` (stay near the pre-update weights).
      l2: weight of ``‖w‖²``.
      edge: samples ignored at each end of the recorded window (spline end effects).
      require_improvement: reject an update whose weights fit the buffer worse than
        the previous ones (the previous weights are kept, as for a non-finite result).
    """

    steps: int = 50
    batch_size: int = 256
    learning_rate: float = 1e-3
    prox: float = 1e-3
    l2: float = 0.0
    edge: int = 5
    require_improvement: bool = True

    def __post_init__(self):
        if self.steps < 0 or self.batch_size < 1 or self.edge < 0:
            raise ValueError("SlowUpdateConfig needs steps >= 0, batch_size >= 1, edge >= 0")
        if not (self.learning_rate > 0 and self.prox >= 0 and self.l2 >= 0):
            raise ValueError("SlowUpdateConfig needs learning_rate > 0, prox >= 0, l2 >= 0")


@struct.dataclass
class SlowUpdateGains:
    """The traced hyperparameters of a slow update (a sweep may batch them).

    ``learning_rate`` (> 0), ``prox`` and ``l2`` (>= 0) as in :class:`SlowUpdateConfig`.
    """

    learning_rate: jnp.ndarray
    prox: jnp.ndarray
    l2: jnp.ndarray


def slow_update_gains(learning_rate=1e-3, prox=1e-3, l2=0.0) -> SlowUpdateGains:
    """Validated :class:`SlowUpdateGains`."""
    if not (float(learning_rate) > 0 and float(prox) >= 0 and float(l2) >= 0):
        raise ValueError(
            f"slow update needs learning_rate > 0, prox >= 0, l2 >= 0; got "
            f"{learning_rate}, {prox}, {l2}"
        )
    f = jnp.float32
    return SlowUpdateGains(f(learning_rate), f(prox), f(l2))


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


def buffer_mse(network, weights, stats, a, x, y, sample_weights):
    """Weighted mean over samples and joints of ``(Y(x) a − y)²`` with ``a`` frozen.

    ``x`` ``(C, 4, n)`` holds ``(θ̇, θ, θ̇, θ̈)`` per sample, ``y`` ``(C, n)`` the commands.
    """
    p = {"weights": weights, "stats": stats}
    pred = jax.vmap(lambda xi: network.sample_regressor(p, xi[1], xi[0], xi[3]) @ a)(x)
    err = jnp.sum(jnp.square(pred - y), axis=-1)
    return jnp.sum(sample_weights * err) / jnp.maximum(jnp.sum(sample_weights), 1.0) / y.shape[-1]


def _sum_sq(tree):
    return sum(jnp.sum(jnp.square(leaf)) for leaf in jax.tree_util.tree_leaves(tree))


def slow_update_loss(network, weights, weights_before, stats, a, x, y, sample_weights, gains):
    """The slow update's objective: :func:`buffer_mse` ``+ prox ‖w − w_before‖² + l2 ‖w‖²``."""
    diff = jax.tree_util.tree_map(jnp.subtract, weights, weights_before)
    return (
        buffer_mse(network, weights, stats, a, x, y, sample_weights)
        + gains.prox * _sum_sq(diff)
        + gains.l2 * _sum_sq(weights)
    )


def slow_update(
    network,
    cfg: SlowUpdateConfig,
    regressor_params,
    a,
    buf: Buffer,
    dt: float,
    key,
    gains: SlowUpdateGains | None = None,
):
    """Train the regressor's weights on the buffer with ``a`` frozen.

    ``dt`` is the spacing of the buffer's samples; ``gains`` (traced) override the
    learning rate and regularisation weights of ``cfg``.

    Returns:
      ``(new_regressor_params, info)``: ``info`` has the buffer MSE before and after
      and whether the update was accepted (finite), and ``weight_change``, the global
      norm of the change of the weights (0 if rejected).
    """
    if gains is None:
        gains = slow_update_gains(cfg.learning_rate, cfg.prox, cfg.l2)
    x, y, usable = buffer_samples(buf, dt, cfg.edge)
    w0 = regressor_params["weights"]
    stats = regressor_params["stats"]

    def mse_on(w, idx, weights):
        return buffer_mse(network, w, stats, a, x[idx], y[idx], weights)

    def loss(w, idx, weights):
        return slow_update_loss(network, w, w0, stats, a, x[idx], y[idx], weights, gains)

    opt = optax.adam(gains.learning_rate)
    prob = usable.astype(jnp.float32) / jnp.maximum(jnp.sum(usable), 1)
    all_idx = jnp.arange(buf.capacity)

    def step(carry, k):
        w, st = carry
        idx = jax.random.choice(k, buf.capacity, (cfg.batch_size,), p=prob)
        g = jax.grad(loss)(w, idx, jnp.ones(cfg.batch_size))
        upd, st = opt.update(g, st, w)
        return (optax.apply_updates(w, upd), st), None

    keys = jax.random.split(key, cfg.steps)
    (w1, _), _ = jax.lax.scan(step, (w0, opt.init(w0)), keys)
    ok = jnp.all(
        jnp.asarray([jnp.all(jnp.isfinite(leaf)) for leaf in jax.tree_util.tree_leaves(w1)])
    )
    ok = ok & (jnp.sum(usable) > 0)
    mask = usable.astype(jnp.float32)
    mse_before = mse_on(w0, all_idx, mask)
    if cfg.require_improvement:
        ok = ok & (mse_on(w1, all_idx, mask) <= mse_before)
    w_new = jax.tree_util.tree_map(lambda n, o: jnp.where(ok, n, o), w1, w0)
    info = {
        "mse_before": mse_before,
        "mse_after": mse_on(w_new, all_idx, mask),
        "accepted": ok,
        "samples": jnp.sum(usable),
        "weight_change": optax.tree.norm(jax.tree_util.tree_map(jnp.subtract, w_new, w0)),
    }
    return {"weights": w_new, "stats": stats}, info
