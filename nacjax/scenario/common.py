"""What the paper's scenarios share: field checks, networks, batches, output files.

A config field is either *traced* (it becomes a leaf of the rollout's inputs, so a
sweep can batch it), declared where the field is defined with :func:`traced`, or
*static* (it changes a shape or the program: horizon, control rate, buffer size,
update steps); :func:`nacjax.scenario.fields.static_key` collects the static ones.
"""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import checkpoint


class ConfigError(ValueError):
    """A scenario config field is unknown or out of range."""


def label(config, name: str) -> str:
    """How an error names field ``name`` of a scenario or of one of its sections."""
    section = getattr(config, "section", None)
    return f"{section}.{name}" if section else f"{config.name}: {name}"


def check_positive(config, *names, allow_zero=False, allow_inf=False):
    for n in names:
        v = np.asarray(getattr(config, n), dtype=float)
        finite = np.isfinite(v) | (allow_inf & (v == np.inf))
        bad = ~finite | ((v < 0) if allow_zero else (v <= 0))
        if np.any(bad):
            rel = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{label(config, n)} must be finite and {rel}, got {v.tolist()}")


def check_order(config, *names):
    """Event times must not decrease in the order given."""
    vals = [getattr(config, n) for n in names]
    for (a, va), (b, vb) in itertools.pairwise(zip(names, vals, strict=True)):
        if vb < va:
            where = getattr(config, "section", None) or config.name
            raise ConfigError(f"{where}: events out of order: {b} = {vb} s < {a} = {va} s")


def check_multiple(config, name: str, unit: float, what: str):
    v = getattr(config, name)
    if math.isfinite(v) and abs(v / unit - round(v / unit)) > 1e-6:
        raise ConfigError(f"{label(config, name)} = {v} s must be a multiple of {what} ({unit} s)")


def per_joint(config, name: str, n: int) -> np.ndarray:
    """Field ``name`` of ``config`` as one value per joint (1 value: every joint)."""
    v = np.asarray(getattr(config, name), dtype=np.float32).reshape(-1)
    if v.size == 1:
        v = np.full((n,), v[0], np.float32)
    if v.shape != (n,):
        raise ConfigError(f"{label(config, name)} needs 1 or {n} values, got {v.size}")
    return v


def traced(default, at: str | None = None, tune: bool = False, lower=None):
    """A scenario field that is a rollout input (batchable by a sweep), with ``default``.

    ``at``: the leaf of a rollout's traced inputs that holds the field's value, a dotted
    path from ``inputs`` (:class:`~nacjax.loops.fast.RolloutInputs`) or ``schedule``
    (:class:`~nacjax.loops.slow.SlowSchedule`), ``'inputs.gains.adaptive.lam'``: the
    lowering (:mod:`nacjax.scenario.lower`) writes the value there, as float32 in the
    leaf's shape (one value for every joint where the leaf has one per joint). ``lower``:
    where the leaf holds not the value itself but a function of the field's section,
    ``lower(section) -> leaf value`` (the first update's time: never without online
    learning). None of ``at`` where the value is transformed on its way elsewhere (a
    seed into a key, a reference's parameters into its sinusoids). ``tune``: tunable by
    gradient (a positive value at ``at``, held there as it is). Tuning, its bounds, the
    lowering and the tests read these; nothing else lists them.
    """
    if tune and (at is None or lower is not None):
        raise ValueError("a tunable field needs the leaf it lives at (at=...), as it is")
    if lower is not None and at is None:
        raise ValueError("a lowered field needs the leaf it lives at (at=...)")
    meta = {"traced": True, "at": at, "tune": tune, "lower": lower}
    return dataclasses.field(default=default, metadata=meta)


def default_of(where, name: str):
    """The default of keyword ``name`` of the function ``where`` or of field ``name`` of
    the dataclass ``where``: a section's default read from the library's one home."""
    if dataclasses.is_dataclass(where):
        return {f.name: f.default for f in dataclasses.fields(where)}[name]
    return inspect.signature(where).parameters[name].default


_NETWORK_CACHE: dict = {}


def load_network(name_or_path: str):
    """``(network, params)`` of a shipped network (a folder name under
    ``assets/networks/``: ``'baxter'``, ``'baxter-position'``, ``'pendulum'``), a
    checkpoint path, or the output folder of ``nacjax train`` (its ``network/``)."""
    if name_or_path not in _NETWORK_CACHE:
        if checkpoint.is_shipped(name_or_path):
            net, params, _ = checkpoint.shipped(name_or_path)
        else:
            path = Path(name_or_path)
            if (path / "network" / "config.json").exists():  # nacjax train's --out
                path = path / "network"
            net, params, _ = checkpoint.restore(path)
        _NETWORK_CACHE[name_or_path] = (net, params)
    return _NETWORK_CACHE[name_or_path]


def stack_trees(trees):
    """Stack the trees leaf by leaf along a new leading axis.

    Stacked on the host, one transfer per leaf: ``jnp.stack`` of thousands of arrays
    compiles one concatenation with that many operands, which takes minutes.
    """
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *trees)


def index_tree(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def diverged(e, bound: float) -> bool:
    e = np.asarray(e)
    return bool((~np.isfinite(e)).any() or np.nanmax(np.abs(e)) > bound)
