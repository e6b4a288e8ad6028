"""Offline training of the regressor network (paper: "Network Training for Initialization").

Inputs ``(θ̇, θ, θ̇, θ̈)`` measured, target the commanded ``θ_m``; Adam at 1e-3,
random batches of 256, MSE plus L2 on all weights, 5 epochs by default. The data set
is split by trajectory (:mod:`nacjax.training.splits`).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm.auto import tqdm

from nacjax import _xla
from nacjax.networks import NetworkParams, RegressorNetwork
from nacjax.storage import fingerprint, load_npz, save_npz
from nacjax.training.dataset import Dataset
from nacjax.training.splits import Samples, input_stats, split_samples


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


def _steps_program(loss, opt, xd, yd):
    """``run_steps(trainable, opt_state, idx) -> (trainable, opt_state, mses)``: one
    compiled call of Adam steps, a step per row of batch indices ``idx``."""

    @_xla.jit(mjx=False)
    def run_steps(trainable, opt_state, idx):
        def body(carry, b):
            tr, st = carry
            (total, mse), g = jax.value_and_grad(loss, has_aux=True)(tr, xd[b], yd[b])
            upd, st = opt.update(g, st, tr)
            return (optax.apply_updates(tr, upd), st), mse

        (trainable, opt_state), mses = jax.lax.scan(body, (trainable, opt_state), idx)
        return trainable, opt_state, mses

    return run_steps


@dataclasses.dataclass
class _Progress:
    """Where training stands: the trained weights, Adam's state, the PRNG key, the best
    ``(weights, validation MSE, epoch)``, the epochs done and their history."""

    trainable: dict
    opt_state: object
    key: jax.Array
    best: tuple
    first: int = 0
    history: list = dataclasses.field(default_factory=list)

    def tree(self, cfg: TrainConfig):
        """What the state file holds (the best weights too, with ``patience``)."""
        if cfg.patience:
            return (self.trainable, self.opt_state, self.best[0])
        return (self.trainable, self.opt_state)


def _state_tag(network, ds: Dataset, cfg: TrainConfig, params, drop) -> str:
    """The fingerprint of a run: its config, network, data, starting weights and drop."""
    return fingerprint(
        dataclasses.asdict(cfg),
        dataclasses.asdict(network.config),
        *(np.asarray(x) for x in (ds.theta_m, ds.q, ds.qd, ds.qdd)),
        *(np.asarray(x) for x in jax.tree_util.tree_leaves(params)),
        *(() if drop is None else (np.asarray(drop, bool),)),
    )


def _resume(state_path, tag: str, cfg: TrainConfig, pr: _Progress) -> _Progress:
    """``pr`` continued from the state saved at ``state_path`` by this run, if any."""
    saved = _load_state(state_path, tag, pr.tree(cfg))
    if saved is not None:
        tree, key, first, history = saved
        pr = dataclasses.replace(pr, trainable=tree[0], opt_state=tree[1], key=key)
        pr.first, pr.history = first, history
        if cfg.patience and history:
            val = [h["validation_mse"] for h in history]
            pr.best = (tree[2], min(val), int(np.argmin(val)) + 1)
    elif Path(state_path).exists():
        why = "cannot be read" if load_npz(state_path) is None else "is of another run"
        print(
            f"train: {state_path} {why}; it is not used, and training starts at epoch 0",
            file=sys.stderr,
        )
    return pr


def _epochs(run_steps, validate, data: Samples, cfg: TrainConfig, pr: _Progress, bar, save):
    """The epochs left (each a permutation of the training samples in compiled chunks
    of steps), until ``cfg.epochs`` or ``cfg.patience`` epochs after the best;
    ``validate(trainable)``: the validation MSE; ``save(pr, epochs_done)`` after each."""
    steps_per_epoch = len(data.x_tr) // cfg.batch_size
    # steps per compiled call: the largest divisor of an epoch up to 50, so every
    # call has one shape and every sample is seen once per epoch
    chunk = max(d for d in range(1, min(50, steps_per_epoch) + 1) if steps_per_epoch % d == 0)
    for epoch in range(pr.first, cfg.epochs):
        if cfg.patience and epoch - pr.best[2] >= cfg.patience:
            break  # stopped here before (a resumed run)
        pr.key, k_perm = jax.random.split(pr.key)
        perm = np.asarray(jax.random.permutation(k_perm, len(data.x_tr)))[
            : steps_per_epoch * cfg.batch_size
        ]
        batches = perm.reshape(steps_per_epoch, cfg.batch_size)
        running = []
        for start in range(0, steps_per_epoch, chunk):
            idx = batches[start : start + chunk]
            pr.trainable, pr.opt_state, mses = run_steps(
                pr.trainable, pr.opt_state, jnp.asarray(idx)
            )
            running.extend(np.asarray(mses).tolist())
            bar.update(chunk)
            bar.set_postfix(epoch=epoch + 1, loss=f"{np.mean(running[-chunk:]):.3e}")
        entry = {"train_mse": float(np.mean(running))}
        if cfg.patience:
            entry["validation_mse"] = validate(pr.trainable)
            if entry["validation_mse"] < pr.best[1]:
                pr.best = (pr.trainable, entry["validation_mse"], epoch + 1)
        pr.history.append(entry)
        if cfg.patience:  # the early-stopping state where the bar shows it
            left = cfg.patience - (epoch + 1 - pr.best[2])
            bar.set_postfix(
                epoch=epoch + 1,
                best=pr.best[2],
                stops_in=f"{left} epochs",
                val=f"{entry['validation_mse']:.3e}",
            )
        save(pr, epoch + 1)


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
    data = split_samples(network, ds, cfg, drop)
    key = jax.random.PRNGKey(cfg.seed)
    k_init, key = jax.random.split(key)
    params = init if init is not None else network.init(k_init, stats=input_stats(data.x_tr))
    loss, _ = make_loss(network, params, cfg.l2)
    opt = optax.adam(cfg.learning_rate)
    trainable = _trainable(params)
    # best: weights, validation MSE, epoch (1-based)
    pr = _Progress(trainable, opt.init(trainable), key, best=(trainable, np.inf, 0))
    run_steps = _steps_program(loss, opt, jnp.asarray(data.x_tr), jnp.asarray(data.y_tr))
    steps_per_epoch = len(data.x_tr) // cfg.batch_size
    t0 = time.perf_counter()
    tag = None
    if state_path is not None:
        tag = _state_tag(network, ds, cfg, params, drop)
        pr = _resume(state_path, tag, cfg, pr)

    def save(pr: _Progress, epochs_done: int) -> None:
        if state_path is not None:
            _save_state(state_path, tag, pr.tree(cfg), pr.key, epochs_done, pr.history)

    bar = tqdm(
        total=cfg.epochs * steps_per_epoch,
        initial=pr.first * steps_per_epoch,
        desc="train" if not cfg.patience else f"train (stops {cfg.patience} epochs after the best)",
        unit="step",
        disable=not progress,
        mininterval=1.0,
    )
    validate = lambda tr: evaluate(network, _with(params, tr), *data.xy_val)["mse"]  # noqa: E731
    _epochs(run_steps, validate, data, cfg, pr, bar, save)
    bar.close()
    if cfg.patience:
        _say_stopped(pr, progress)
    train_s = time.perf_counter() - t0
    params = _with(params, pr.best[0] if cfg.patience else pr.trainable)
    report = _report(network, params, ds, cfg, data, pr, train_s, steps_per_epoch)
    return TrainResult(params=params, opt_state=pr.opt_state, report=report)


def _say_stopped(pr: _Progress, progress: bool) -> None:
    """Where early stopping stopped, and a warning where the first epoch was the best."""
    epochs_run = len(pr.history)
    if progress:
        print(
            f"train: stopped after {epochs_run} epochs; the weights of epoch {pr.best[2]} "
            "(the best validation error) are kept",
            file=sys.stderr,
        )
    if pr.best[2] == 1 and epochs_run > 1:
        print(
            "train: warning: the validation error was lowest after the first epoch: "
            "later epochs fit the training trajectories but not the held-out ones (more "
            "--n-traj, a lower learning rate, or more L2)",
            file=sys.stderr,
        )


def _report(network, params, ds, cfg, data: Samples, pr: _Progress, train_s, steps_per_epoch):
    epochs_run, history, best = len(pr.history), pr.history, pr.best
    return {
        "epochs": epochs_run,
        "steps": epochs_run * steps_per_epoch,
        "train_seconds": train_s,
        "train_samples": len(data.x_tr),
        "test_samples": len(data.x_te),
        "train_trajectories": sorted({s[0] for s in data.train}),
        "test_trajectories": sorted({s[0] for s in data.test}),
        "split": "by trajectory"
        if ds.q.shape[0] > 1
        else "in time (last part of the one trajectory)",
        "epoch_train_mse": [h["train_mse"] for h in history],
        **(
            {
                "epoch_validation_mse": [h["validation_mse"] for h in history],
                "best_epoch": best[2],
                "validation_trajectories": sorted({s[0] for s in data.val}),
            }
            if cfg.patience
            else {}
        ),
        "resumed_from_epoch": pr.first,
        "warnings": (
            ["the validation error was lowest after the first epoch; its weights are kept"]
            if cfg.patience and best[2] == 1 and epochs_run > 1
            else []
        ),
        "test": evaluate(network, params, data.x_te, data.y_te),
        "device": jax.devices()[0].device_kind,
    }
