"""Offline training of the regressor network (paper: "Network Training for Initialization").

Inputs ``(θ̇, θ, θ̇, θ̈)`` measured, target the commanded ``θ_m``; Adam at 1e-3,
random batches of 256, MSE plus L2 on all weights, 5 epochs by default.

Split by trajectory: the trajectories are shuffled with the seed and the first
``ceil(test_fraction · n_traj)`` are the test set, so no test sample shares a
trajectory with a training sample. A single trajectory (the pendulum's multisine)
is split in time instead: its last ``test_fraction`` is the test set.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm.auto import tqdm

from nacjax import _xla
from nacjax.networks import InputStats, NetworkParams, RegressorNetwork
from nacjax.storage import fingerprint, load_npz, save_npz
from nacjax.training.dataset import Dataset, DatasetError


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Offline training settings (paper values as defaults).

    Attributes:
      epochs: passes over the training set.
      learning_rate: Adam step size.
      batch_size: samples per step.
      l2: weight of the L2 penalty on all weights (the paper's "L2 regularization").
      test_fraction: share of trajectories (or of time, for one trajectory) held out.
      seed: PRNG seed for initialisation, split and batches.
      patience: epochs without a better validation MSE after which training stops,
        keeping the best epoch's weights (``epochs`` the most; the same share again of
        the training trajectories is held out for it). 0: exactly ``epochs`` epochs.
    """

    epochs: int = 5
    learning_rate: float = 1e-3
    batch_size: int = 256
    l2: float = 1e-6
    test_fraction: float = 0.2
    seed: int = 0
    patience: int = 0

    def __post_init__(self):
        if not (isinstance(self.epochs, int) and self.epochs >= 1):
            raise ValueError(f"epochs must be an integer >= 1, got {self.epochs!r}")
        if not (self.learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if not (isinstance(self.batch_size, int) and self.batch_size >= 1):
            raise ValueError(f"batch_size must be an integer >= 1, got {self.batch_size!r}")
        if not (self.l2 >= 0):
            raise ValueError(f"l2 must be >= 0, got {self.l2}")
        if not (0 < self.test_fraction < 1):
            raise ValueError(f"test_fraction must be in (0, 1), got {self.test_fraction}")
        if not (isinstance(self.patience, int) and self.patience >= 0):
            raise ValueError(f"patience must be an integer >= 0, got {self.patience!r}")


def split(ds: Dataset, test_fraction: float, seed: int):
    """``(train, test)`` lists of ``(trajectory, start, stop)`` slices."""
    n_traj, T = ds.q.shape[:2]
    if n_traj == 1:
        cut = int(round(T * (1 - test_fraction)))
        return [(0, 0, cut)], [(0, cut, T)]
    order = np.random.default_rng(seed).permutation(n_traj)
    n_test = max(1, math.ceil(test_fraction * n_traj))
    if n_test >= n_traj:
        raise DatasetError(
            f"{n_traj} trajectories leave none for training at test_fraction {test_fraction}"
        )
    return [(int(i), 0, T) for i in sorted(order[n_test:])], [
        (int(i), 0, T) for i in sorted(order[:n_test])
    ]


def _split_slices(slices, fraction: float, seed: int):
    """``slices`` into two parts, the second ``fraction`` of the trajectories (or of the
    time of one)."""
    if len(slices) == 1:
        i, a, b = slices[0]
        cut = a + int(round((b - a) * (1 - fraction)))
        return [(i, a, cut)], [(i, cut, b)]
    order = np.random.default_rng(seed).permutation(len(slices))
    n = max(1, math.ceil(fraction * len(slices)))
    if n >= len(slices):
        raise DatasetError(f"{len(slices)} training trajectories leave none after validation")
    return [slices[k] for k in sorted(order[n:])], [slices[k] for k in sorted(order[:n])]


def samples(ds: Dataset, slices, drop=None):
    """Inputs ``(M, 4, n)`` as ``(θ̇, θ, θ̇, θ̈)`` and targets ``(M, n)``; ``drop``: an
    ``(n_traj, T)`` mask of the states left out."""
    keep = [slice(None) if drop is None else ~np.asarray(drop[i, a:b], bool) for i, a, b in slices]
    x = [
        np.stack([ds.qd[i, a:b], ds.q[i, a:b], ds.qd[i, a:b], ds.qdd[i, a:b]], axis=1)[k]
        for (i, a, b), k in zip(slices, keep, strict=True)
    ]
    y = [ds.theta_m[i, a:b][k] for (i, a, b), k in zip(slices, keep, strict=True)]
    return np.concatenate(x).astype(np.float32), np.concatenate(y).astype(np.float32)


def input_stats(x) -> InputStats:
    std = x.std(axis=0)
    return InputStats(
        mean=jnp.asarray(x.mean(axis=0)), std=jnp.asarray(np.where(std > 1e-6, std, 1.0))
    )


def _trainable(params: NetworkParams):
    return {"weights": params.regressor["weights"], "a": params.a}


def _with(params: NetworkParams, trainable) -> NetworkParams:
    return NetworkParams(
        regressor={**params.regressor, "weights": trainable["weights"]}, a=trainable["a"]
    )


def make_loss(network: RegressorNetwork, base: NetworkParams, l2: float):
    def predict(trainable, x):
        p = _with(base, trainable)
        return jax.vmap(lambda xi: network.apply(p, xi[0], xi[1], xi[2], xi[3]))(x)

    def loss(trainable, x, y):
        mse = jnp.mean(jnp.square(predict(trainable, x) - y))
        reg = sum(jnp.sum(jnp.square(w)) for w in jax.tree_util.tree_leaves(trainable))
        return mse + l2 * reg, mse

    return loss, predict


def evaluate(network: RegressorNetwork, params: NetworkParams, x, y) -> dict:
    """Test MSE and per-joint normalised RMS error (RMS error / RMS of the target's variation)."""
    pred = np.asarray(
        _xla.jit(jax.vmap(lambda xi: network.apply(params, xi[0], xi[1], xi[2], xi[3])), mjx=False)(
            x
        )
    )
    err = pred - y
    spread = y.std(axis=0)
    return {
        "mse": float(np.mean(err**2)),
        "rmse_per_joint": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "normalised_error_per_joint": (
            np.sqrt(np.mean(err**2, axis=0)) / np.where(spread > 0, spread, 1)
        ).tolist(),
    }


@dataclasses.dataclass
class TrainResult:
    params: NetworkParams
    opt_state: object
    report: dict


def _save_state(path, tag, tree, key, epochs_done: int, history) -> None:
    leaves = jax.tree_util.tree_leaves(tree)
    arrays = {f"leaf_{i:04d}": np.asarray(x) for i, x in enumerate(leaves)}
    meta = {"fingerprint": tag, "epochs_done": epochs_done, "history": history}
    save_npz(path, meta, key=np.asarray(key), **arrays)


def _load_state(path, tag, like):
    """``(tree, key, epochs_done, history)`` saved by :func:`_save_state` for the same
    run (``tag``) with the structure of ``like``; ``None`` otherwise."""
    saved = load_npz(path)
    if saved is None or saved[1].get("fingerprint") != tag:
        return None
    arrays, meta = saved
    leaves, treedef = jax.tree_util.tree_flatten(like)
    new = [arrays.get(f"leaf_{i:04d}") for i in range(len(leaves))]
    if any(n is None or n.shape != np.shape(o) for n, o in zip(new, leaves, strict=True)):
        return None
    tree = jax.tree_util.tree_unflatten(
        treedef,
        [jnp.asarray(n, dtype=jnp.asarray(o).dtype) for n, o in zip(new, leaves, strict=True)],
    )
    key = jnp.asarray(arrays["key"], dtype=jnp.uint32)
    return tree, key, int(meta["epochs_done"]), list(meta["history"])


def train(
    network: RegressorNetwork,
    ds: Dataset,
    cfg: TrainConfig = TrainConfig(),
    progress: bool = True,
    init: NetworkParams | None = None,
    state_path: str | Path | None = None,
    drop=None,
) -> TrainResult:
    """Train ``network`` on ``ds``; returns the parameters, Adam state and a report.

    ``drop``: an ``(n_traj, T)`` mask of states to leave out of every split (states the
    real arm cannot reach, :func:`nacjax.training.dataset.self_contact_mask`).

    With ``state_path``, the weights, Adam state and PRNG key are saved there after
    every epoch (atomically); a state already there from the same data, network and
    config is continued from, so an interrupted training resumes where it stopped
    and ends with the same weights as an uninterrupted one. A damaged state file is
    ignored (training starts over).
    """
    ds.validate()
    if ds.n_joints != network.config.n_joints:
        raise DatasetError(
            f"data set has {ds.n_joints} joints, the network {network.config.n_joints}"
        )
    train_sl, test_sl = split(ds, cfg.test_fraction, cfg.seed)
    val_sl = []
    if cfg.patience:
        train_sl, val_sl = _split_slices(train_sl, cfg.test_fraction, cfg.seed + 1)
    if drop is not None and np.shape(drop) != ds.q.shape[:2]:
        raise DatasetError(f"drop must be (n_traj, T) = {ds.q.shape[:2]}, got {np.shape(drop)}")
    x_tr, y_tr = samples(ds, train_sl, drop)
    x_te, y_te = samples(ds, test_sl, drop)
    xy_val = samples(ds, val_sl, drop) if val_sl else None
    if not len(x_te) or (xy_val is not None and not len(xy_val[0])):
        raise DatasetError("no test or validation samples are left after dropping states")
    if len(x_tr) < cfg.batch_size:
        raise DatasetError(
            f"{len(x_tr)} training samples, fewer than one batch of {cfg.batch_size}"
        )
    key = jax.random.PRNGKey(cfg.seed)
    k_init, key = jax.random.split(key)
    params = init if init is not None else network.init(k_init, stats=input_stats(x_tr))
    loss, _ = make_loss(network, params, cfg.l2)
    opt = optax.adam(cfg.learning_rate)
    trainable = _trainable(params)
    opt_state = opt.init(trainable)
    best = (trainable, np.inf, 0)  # weights, validation MSE, epoch (1-based)
    xd, yd = jnp.asarray(x_tr), jnp.asarray(y_tr)
    steps_per_epoch = len(x_tr) // cfg.batch_size
    # steps per compiled call: the largest divisor of an epoch up to 50, so every
    # call has one shape and every sample is seen once per epoch
    chunk = max(d for d in range(1, min(50, steps_per_epoch) + 1) if steps_per_epoch % d == 0)

    @_xla.jit(mjx=False)
    def run_steps(trainable, opt_state, idx):
        def body(carry, b):
            tr, st = carry
            (total, mse), g = jax.value_and_grad(loss, has_aux=True)(tr, xd[b], yd[b])
            upd, st = opt.update(g, st, tr)
            return (optax.apply_updates(tr, upd), st), mse

        (trainable, opt_state), mses = jax.lax.scan(body, (trainable, opt_state), idx)
        return trainable, opt_state, mses

    t0 = time.perf_counter()
    history = []
    first = 0
    tag = None
    if state_path is not None:
        tag = fingerprint(
            dataclasses.asdict(cfg),
            dataclasses.asdict(network.config),
            *(np.asarray(x) for x in (ds.theta_m, ds.q, ds.qd, ds.qdd)),
            *(np.asarray(x) for x in jax.tree_util.tree_leaves(params)),
            *(() if drop is None else (np.asarray(drop, bool),)),
        )
        like = (trainable, opt_state, best[0]) if cfg.patience else (trainable, opt_state)
        saved = _load_state(state_path, tag, like)
        if saved is not None:
            tree, key, first, history = saved
            trainable, opt_state = tree[:2]
            if cfg.patience and history:
                val = [h["validation_mse"] for h in history]
                best = (tree[2], min(val), int(np.argmin(val)) + 1)
        elif Path(state_path).exists():
            why = "cannot be read" if load_npz(state_path) is None else "is of another run"
            print(
                f"train: {state_path} {why}; it is not used, and training starts at epoch 0",
                file=sys.stderr,
            )
    bar = tqdm(
        total=cfg.epochs * steps_per_epoch,
        initial=first * steps_per_epoch,
        desc="train" if not cfg.patience else f"train (stops {cfg.patience} epochs after the best)",
        unit="step",
        disable=not progress,
        mininterval=1.0,
    )
    for epoch in range(first, cfg.epochs):
        if cfg.patience and epoch - best[2] >= cfg.patience:
            break  # stopped here before (a resumed run)
        key, k_perm = jax.random.split(key)
        perm = np.asarray(jax.random.permutation(k_perm, len(x_tr)))[
            : steps_per_epoch * cfg.batch_size
        ]
        batches = perm.reshape(steps_per_epoch, cfg.batch_size)
        running = []
        for start in range(0, steps_per_epoch, chunk):
            idx = batches[start : start + chunk]
            trainable, opt_state, mses = run_steps(trainable, opt_state, jnp.asarray(idx))
            running.extend(np.asarray(mses).tolist())
            bar.update(chunk)
            bar.set_postfix(epoch=epoch + 1, loss=f"{np.mean(running[-chunk:]):.3e}")
        entry = {"train_mse": float(np.mean(running))}
        if cfg.patience:
            entry["validation_mse"] = evaluate(network, _with(params, trainable), *xy_val)["mse"]
            if entry["validation_mse"] < best[1]:
                best = (trainable, entry["validation_mse"], epoch + 1)
        history.append(entry)
        if cfg.patience:  # the early-stopping state where the bar shows it
            left = cfg.patience - (epoch + 1 - best[2])
            bar.set_postfix(
                epoch=epoch + 1,
                best=best[2],
                stops_in=f"{left} epochs",
                val=f"{entry['validation_mse']:.3e}",
            )
        if state_path is not None:
            tree = (trainable, opt_state, best[0]) if cfg.patience else (trainable, opt_state)
            _save_state(state_path, tag, tree, key, epoch + 1, history)
    bar.close()
    epochs_run = len(history)
    if cfg.patience:
        trainable = best[0]
        if progress:
            print(
                f"train: stopped after {epochs_run} epochs; the weights of epoch {best[2]} "
                "(the best validation error) are kept",
                file=sys.stderr,
            )
        if best[2] == 1 and epochs_run > 1:
            print(
                "train: warning: the validation error was lowest after the first epoch: "
                "later epochs fit the training trajectories but not the held-out ones (more "
                "--n-traj, a lower learning rate, or more L2)",
                file=sys.stderr,
            )
    train_s = time.perf_counter() - t0
    params = _with(params, trainable)
    report = {
        "epochs": epochs_run,
        "steps": epochs_run * steps_per_epoch,
        "train_seconds": train_s,
        "train_samples": len(x_tr),
        "test_samples": len(x_te),
        "train_trajectories": sorted({s[0] for s in train_sl}),
        "test_trajectories": sorted({s[0] for s in test_sl}),
        "split": "by trajectory"
        if ds.q.shape[0] > 1
        else "in time (last part of the one trajectory)",
        "epoch_train_mse": [h["train_mse"] for h in history],
        **(
            {
                "epoch_validation_mse": [h["validation_mse"] for h in history],
                "best_epoch": best[2],
                "validation_trajectories": sorted({s[0] for s in val_sl}),
            }
            if cfg.patience
            else {}
        ),
        "resumed_from_epoch": first,
        "warnings": (
            ["the validation error was lowest after the first epoch; its weights are kept"]
            if cfg.patience and best[2] == 1 and epochs_run > 1
            else []
        ),
        "test": evaluate(network, params, x_te, y_te),
        "device": jax.devices()[0].device_kind,
    }
    return TrainResult(params=params, opt_state=opt_state, report=report)
