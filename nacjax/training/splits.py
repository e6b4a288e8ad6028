"""The data set's splits and their samples for offline training.

Split by trajectory: the trajectories are shuffled with the seed and the first
``ceil(test_fraction · n_traj)`` are the test set, so no test sample shares a
trajectory with a training sample. A single trajectory (the pendulum's multisine)
is split in time instead: its last ``test_fraction`` is the test set. With early
stopping the same share again of the training part is held out for validation.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from nacjax.networks import InputStats, RegressorNetwork
from nacjax.training.dataset import Dataset, DatasetError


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
    """The network's input normalisation: mean and spread of the training inputs ``x``
    per feature (a spread of 1 where a feature does not vary)."""
    std = x.std(axis=0)
    return InputStats(
        mean=jnp.asarray(x.mean(axis=0)), std=jnp.asarray(np.where(std > 1e-6, std, 1.0))
    )


class Samples(NamedTuple):
    """The splits' slices and samples (``val``/``xy_val``: with ``patience`` only)."""

    train: list
    test: list
    val: list
    x_tr: np.ndarray
    y_tr: np.ndarray
    x_te: np.ndarray
    y_te: np.ndarray
    xy_val: tuple | None


def split_samples(network: RegressorNetwork, ds: Dataset, cfg, drop) -> Samples:
    """The data checked against the network, split as ``cfg`` says (a
    :class:`~nacjax.training.train.TrainConfig`: test fraction, seed, patience, batch
    size), and each split's samples (the states ``drop`` marks left out)."""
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
    return Samples(train_sl, test_sl, val_sl, x_tr, y_tr, x_te, y_te, xy_val)
