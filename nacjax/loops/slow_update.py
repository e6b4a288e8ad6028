"""The slow update (paper: "Online Backpropagation"): a few Adam steps on the
regressor's internal weights with the output layer ``a`` frozen, minimising the MSE
of ``θ_m = Y(θ̇, θ, θ̇, θ̈) a`` on the buffer plus a pull toward the pre-update weights
and/or L2. A pure function, usable inside the jitted slow loop.

What it fits is ``SlowUpdateConfig.target`` (:data:`~nacjax.loops.buffer.TARGETS`):
``'command'``, the paper's, the applied command ``θ_m`` at the measured motion; or
``'adaptive'``, DMRAC's (Joshi & Chowdhary 2019): the inner layers retrained so that
``Y(x_i) a`` with the current ``a`` reproduces the adaptive element's recorded output
``ν_i = Y_i(x_i) â_i`` (its estimate of the uncertainty, the weights and ``â`` of the
sample's tick) at the regressor's own inputs ``x_i``, not the whole command (which
holds the feedback ``−K_s s − k sat(s/φ)`` too).

A non-finite result, or one that fits worse than before, is rejected: the previous
weights are kept. "Fits" is judged on the whole buffer, or with ``holdout`` on samples
the update did not train on: every ``holdout``-th stretch of ``chunk`` samples is held
out, and only an update that lowers the error there is kept.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from nacjax._tree import safe_norm, tree_where
from nacjax.loops.buffer import TARGETS, Buffer, buffer_samples

# the slow update's matrix-product precisions (SlowUpdateConfig.precision), JAX's names
PRECISIONS = ("highest", "tensorfloat32")


@dataclasses.dataclass(frozen=True)
class SlowUpdateConfig:
    """What shapes one slow regressor update (its rates are traced: :class:`SlowUpdateGains`).

    Attributes:
      steps: Adam steps per update.
      batch_size: samples per step, drawn from the valid part of the buffer.
      edge: samples ignored at each end of the recorded window (spline end effects).
      require_improvement: reject an update whose weights fit worse than the previous
        ones (the previous weights are kept, as for a non-finite result): on the whole
        buffer (no worse), or with ``holdout`` on the held-out samples (strictly better).
      holdout: hold out every ``holdout``-th stretch of ``chunk`` consecutive samples
        from training; they alone decide acceptance (0: none held out).
      chunk: samples per stretch (100: 1 s of the paper's 100 Hz data).
      slope_tolerance: reject an update that changes the command's slope through the
        network's measured-velocity slot, ``∂(Y a)/∂θ̇₂`` (a feedback gain in the
        paper's form, which the buffer's MSE never sees), by more than this on any
        joint (the mean of the diagonal over the judged samples); ``0``: no check.
      target: what the update fits, ``'command'`` (the applied command, the paper's) or
        ``'adaptive'`` (the adaptive element's output ``Y â``, DMRAC's); see the module.
      eval_batch: samples whose activations are alive at once when the buffer's error
        is measured before and after (``0``: the whole buffer at once). Each sample's
        error is the same computation either way and the mean is taken over the whole
        buffer as before; a few hundred keep the update's device memory a tenth of the
        whole buffer's (``benchmarks/update_memory.py``).
      rollouts_at_once: in a batch of rollouts, the updates computed together, the
        batch's in turn in groups of so many (``0``: the whole batch at once). Each
        rollout's update is the same computation either way; a group of a few thousand
        bounds the update's device memory whatever the batch.
      precision: the float32 matrix products of the update (its Adam steps and the
        buffer's error before and after), one of :data:`PRECISIONS`: ``'highest'``,
        full float32 (the default), or ``'tensorfloat32'`` (XLA's ``HIGH``: TF32 on a
        GPU that has it). The fast loop and the physics stay in full float32 whatever
        this says; a CPU computes both alike.
    """

    steps: int = 50
    batch_size: int = 256
    edge: int = 5
    require_improvement: bool = True
    holdout: int = 0
    chunk: int = 100
    slope_tolerance: float = 0.0
    eval_batch: int = 0
    rollouts_at_once: int = 0
    target: str = "command"
    precision: str = "highest"

    def __post_init__(self):
        if self.precision not in PRECISIONS:
            raise ValueError(
                f"SlowUpdateConfig.precision must be one of {PRECISIONS}, got {self.precision!r}"
            )
        if self.target not in TARGETS:
            raise ValueError(
                f"SlowUpdateConfig.target must be one of {TARGETS}, got {self.target!r}"
            )
        if self.steps < 0 or self.batch_size < 1 or self.edge < 0:
            raise ValueError("SlowUpdateConfig needs steps >= 0, batch_size >= 1, edge >= 0")
        if self.eval_batch < 0 or self.rollouts_at_once < 0:
            raise ValueError(
                "SlowUpdateConfig.eval_batch and rollouts_at_once must be >= 0, got "
                f"{self.eval_batch}, {self.rollouts_at_once}"
            )
        if not self.slope_tolerance >= 0:
            raise ValueError(
                f"SlowUpdateConfig.slope_tolerance must be >= 0, got {self.slope_tolerance}"
            )
        if self.holdout < 0 or self.holdout == 1 or self.chunk < 1:
            raise ValueError(
                "SlowUpdateConfig needs holdout = 0 (none) or >= 2 (every holdout-th stretch "
                f"held out) and chunk >= 1; got holdout={self.holdout}, chunk={self.chunk}"
            )


@struct.dataclass
class UpdateInfo:
    """What one slow update did (traced; a leading axis per rollout in a batch).

    Attributes:
      mse_before: MSE of the weights before the update on the samples that judge it
        (the usable ones; with ``holdout``, the held-out ones).
      mse_after: the same of the weights kept (the old ones if rejected).
      accepted: the new weights are finite (and fit better, if required).
      samples: usable samples the update trained on.
      weight_change: global norm of the change of the weights (0 if rejected).
      slope_change: the candidate's largest change of the velocity slope (see
        ``SlowUpdateConfig.slope_tolerance``; 0 where it is not checked).
    """

    mse_before: jnp.ndarray
    mse_after: jnp.ndarray
    accepted: jnp.ndarray
    samples: jnp.ndarray
    weight_change: jnp.ndarray
    slope_change: jnp.ndarray

    @classmethod
    def none(cls) -> UpdateInfo:
        """The record of a block with no update."""
        zero = jnp.float32(0.0)
        return cls(zero, zero, jnp.bool_(False), jnp.int32(0), zero, zero)


@struct.dataclass
class SlowUpdateGains:
    """The traced hyperparameters of a slow update (a sweep may batch them); their
    only home (made by :func:`slow_update_gains`, carried as ``SlowSchedule.update``).

    Attributes:
      learning_rate: Adam step size (> 0).
      prox: weight of ``‖w − w_before‖²`` (stay near the pre-update weights; >= 0).
      l2: weight of ``‖w‖²`` (>= 0).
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
    f = np.float32
    return SlowUpdateGains(f(learning_rate), f(prox), f(l2))


def buffer_mse(
    network, weights, stats, a, x, y, sample_weights, eval_batch: int = 0, target="command"
):
    """Weighted mean over samples and joints of ``(Y(x) a − y)²`` with ``a`` frozen.

    ``x`` ``(C, 4, n)`` holds the regressor's inputs per sample, ``y`` ``(C, n)`` the
    targets: for the ``'command'`` target ``(θ̇, θ, θ̇, θ̈)`` (the measured velocity in
    both slots, :meth:`sample_regressor`), for ``'adaptive'`` the four slots as the
    controller evaluated them (``θ̇_r`` and ``θ̇`` differ). ``eval_batch``: the network
    evaluated on so many samples at a time (0: all at once).
    """
    p = {"weights": weights, "stats": stats}

    def predict(xi):
        if target == "adaptive":
            return network.regressor(p, xi[0], xi[1], xi[2], xi[3]) @ a
        return network.sample_regressor(p, xi[1], xi[0], xi[3]) @ a

    if eval_batch:
        pred = jax.lax.map(predict, x, batch_size=eval_batch)
    else:
        pred = jax.vmap(predict)(x)
    err = jnp.sum(jnp.square(pred - y), axis=-1)
    return jnp.sum(sample_weights * err) / jnp.maximum(jnp.sum(sample_weights), 1.0) / y.shape[-1]


def velocity_slope(network, weights, stats, a, x, sample_weights):
    """Per joint, the weighted mean over samples of ``∂(Y(θ̇₁, θ, θ̇₂, θ̈) a)_i/∂θ̇₂,ᵢ``
    at the recorded samples ``x`` ``(C, 4, n)``: the command's gain on the measured
    velocity through the network (the paper's form feeds ``θ̇₂ = θ̇``)."""
    p = {"weights": weights, "stats": stats}

    def command(xi, qd2):
        return network.regressor(p, xi[0], xi[1], qd2, xi[3]) @ a

    def diag(xi):
        return jnp.diagonal(jax.jacfwd(command, argnums=1)(xi, xi[2]))

    d = jax.vmap(diag)(x)
    return jnp.sum(sample_weights[:, None] * d, axis=0) / jnp.maximum(jnp.sum(sample_weights), 1.0)


def _sum_sq(tree):
    return sum(jnp.sum(jnp.square(leaf)) for leaf in jax.tree_util.tree_leaves(tree))


def slow_update_loss(
    network, weights, weights_before, stats, a, x, y, sample_weights, gains, target="command"
):
    """The slow update's objective: :func:`buffer_mse` ``+ prox ‖w − w_before‖² + l2 ‖w‖²``."""
    diff = jax.tree_util.tree_map(jnp.subtract, weights, weights_before)
    return (
        buffer_mse(network, weights, stats, a, x, y, sample_weights, target=target)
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
    gains: SlowUpdateGains,
):
    """Train the regressor's weights on the buffer with ``a`` frozen.

    ``dt`` is the spacing of the buffer's samples; ``cfg`` shapes the update (steps,
    batch, hold-out), ``gains`` (traced) are its learning rate and regularisation.

    Returns:
      ``(new_regressor_params, UpdateInfo)``.
    """
    with jax.default_matmul_precision(cfg.precision):
        return _slow_update(network, cfg, regressor_params, a, buf, dt, key, gains)


def _slow_update(network, cfg, regressor_params, a, buf, dt, key, gains):
    x, y, usable = buffer_samples(buf, dt, cfg.edge, cfg.target)
    train = judge = usable
    if cfg.holdout:
        held = (jnp.arange(buf.capacity) // cfg.chunk) % cfg.holdout == cfg.holdout - 1
        train, judge = usable & ~held, usable & held
    w0 = regressor_params["weights"]
    stats = regressor_params["stats"]

    def mse_on(w, idx, weights):
        return buffer_mse(network, w, stats, a, x[idx], y[idx], weights, cfg.eval_batch, cfg.target)

    def loss(w, idx, weights):
        return slow_update_loss(
            network, w, w0, stats, a, x[idx], y[idx], weights, gains, cfg.target
        )

    opt = optax.adam(gains.learning_rate)
    prob = train.astype(jnp.float32) / jnp.maximum(jnp.sum(train), 1)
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
    ok = ok & (jnp.sum(train) > 0) & (jnp.sum(judge) > 0)
    mask = judge.astype(jnp.float32)
    mse_before = mse_on(w0, all_idx, mask)
    mse_new = mse_on(w1, all_idx, mask)
    if cfg.require_improvement:
        ok = ok & ((mse_new < mse_before) if cfg.holdout else (mse_new <= mse_before))
    slope_change = jnp.float32(0.0)
    if cfg.slope_tolerance:
        before = velocity_slope(network, w0, stats, a, x, mask)
        after = velocity_slope(network, w1, stats, a, x, mask)
        slope_change = jnp.max(jnp.abs(after - before))
        ok = ok & (slope_change <= cfg.slope_tolerance)
    w_new = tree_where(ok, w1, w0)
    info = UpdateInfo(
        mse_before=mse_before,
        mse_after=jnp.where(ok, mse_new, mse_before),  # the MSE of the weights kept
        accepted=ok,
        samples=jnp.sum(train),
        weight_change=safe_norm(jax.tree_util.tree_map(jnp.subtract, w_new, w0)),
        slope_change=slope_change,
    )
    return {"weights": w_new, "stats": stats}, info
