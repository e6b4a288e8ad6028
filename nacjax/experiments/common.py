"""What the paper's scenarios share: config handling, networks, programs, output files.

A scenario is a frozen dataclass of flat, named fields (the paper's values as
defaults). Every field is either *traced* (it becomes a leaf of the rollout's
inputs, so a sweep can batch it), declared where the field is defined with
:func:`traced`, or *static* (it changes a shape or the program: horizon, control
rate, buffer size, update steps). :func:`static_key` collects the static ones;
configs with equal keys share one compiled program.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import typing
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import checkpoint
from nacjax.storage import write_text_atomic


class ConfigError(ValueError):
    """A scenario config field is unknown or out of range."""


def field_names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _coerce(cls, name: str, value):
    hint = typing.get_type_hints(cls)[name]
    origin = typing.get_origin(hint)
    try:
        if hint is bool:
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if hint is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if hint is float:
            return float(value)
        if hint is str:
            return str(value)
        if origin is tuple:
            if isinstance(value, str):
                value = json.loads(value) if value.strip().startswith("[") else value.split(",")
            if np.ndim(value) == 0:
                value = [value]
            return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{cls.__name__}.{name}: cannot read {value!r} as {hint}") from None
    return value


def with_overrides(config, overrides: dict):
    """``config`` with ``overrides`` (field name -> value, strings parsed) applied.

    Unknown names are refused with the list of known ones.
    """
    cls = type(config)
    names = field_names(cls)
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise ConfigError(
            f"unknown field(s) {unknown} for {config.name}; known: {', '.join(names)}"
        )
    return dataclasses.replace(config, **{k: _coerce(cls, k, v) for k, v in overrides.items()})


def parse_set(items: list[str]) -> dict:
    """``['a=1', 'b=x']`` -> ``{'a': '1', 'b': 'x'}`` (values parsed by the config)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set needs NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def check_positive(config, *names, allow_zero=False, allow_inf=False):
    for n in names:
        v = np.asarray(getattr(config, n), dtype=float)
        finite = np.isfinite(v) | (allow_inf & (v == np.inf))
        bad = ~finite | ((v < 0) if allow_zero else (v <= 0))
        if np.any(bad):
            rel = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{config.name}: {n} must be finite and {rel}, got {v.tolist()}")


def check_order(config, *names):
    """Event times must not decrease in the order given."""
    vals = [getattr(config, n) for n in names]
    for (a, va), (b, vb) in itertools.pairwise(zip(names, vals, strict=True)):
        if vb < va:
            raise ConfigError(f"{config.name}: events out of order: {b} = {vb} s < {a} = {va} s")


def check_multiple(config, name: str, unit: float, what: str):
    v = getattr(config, name)
    if math.isfinite(v) and abs(v / unit - round(v / unit)) > 1e-6:
        raise ConfigError(f"{config.name}: {name} = {v} s must be a multiple of {what} ({unit} s)")


def per_joint(config, name: str, n: int) -> np.ndarray:
    v = np.asarray(getattr(config, name), dtype=np.float32).reshape(-1)
    if v.size == 1:
        v = np.full((n,), v[0], np.float32)
    if v.shape != (n,):
        raise ConfigError(f"{config.name}: {name} needs 1 or {n} values, got {v.size}")
    return v


def traced(default):
    """A scenario field that is a rollout input (batchable by a sweep), with ``default``."""
    return dataclasses.field(default=default, metadata={"traced": True})


def traced_fields(cls) -> frozenset[str]:
    """The fields of ``cls`` declared :func:`traced` in it or in any base class (a
    subclass that changes a default, ``P: float = 1e-4``, keeps the field traced)."""
    return frozenset(
        name
        for klass in cls.__mro__
        for name, f in getattr(klass, "__dataclass_fields__", {}).items()
        if f.metadata.get("traced")
    )


def static_key(config) -> tuple:
    """The config's static fields as a hashable key (traced ones left out)."""
    skip = traced_fields(type(config))
    return tuple((f, getattr(config, f)) for f in field_names(type(config)) if f not in skip)


_NETWORK_CACHE: dict = {}


def load_network(name_or_path: str):
    """``(network, params)`` of a shipped network (a folder name under
    ``assets/networks/``: ``'baxter'``, ``'baxter-position'``, ``'pendulum'``) or a
    checkpoint path."""
    if name_or_path not in _NETWORK_CACHE:
        if checkpoint.is_shipped(name_or_path):
            net, params, _ = checkpoint.shipped(name_or_path)
        else:
            net, params, _ = checkpoint.restore(name_or_path)
        _NETWORK_CACHE[name_or_path] = (net, params)
    return _NETWORK_CACHE[name_or_path]


def stack_trees(trees):
    """Stack the trees leaf by leaf along a new leading axis.

    Stacked on the host, one transfer per leaf: ``jnp.stack`` of thousands of arrays
    compiles one concatenation with that many operands (4096 configs of the bench
    workload: 220 s on 2 CPU cores, against 4.4 s here; ``benchmarks/stack_inputs.py``).
    """
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *trees)


def index_tree(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def diverged(e, bound: float) -> bool:
    e = np.asarray(e)
    return bool((~np.isfinite(e)).any() or np.nanmax(np.abs(e)) > bound)


def write_json(path: Path, obj) -> None:
    write_text_atomic(path, json.dumps(obj, indent=1, allow_nan=True) + "\n")


def config_dict(config) -> dict:
    d = dataclasses.asdict(config)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
