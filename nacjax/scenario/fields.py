"""Fields of a nested scenario config by dotted path: overrides, traced/static, JSON.

A scenario holds sections (``run``, ``plant``, ``reference``, ``controller``,
``law``, ``schedule``, ``update``); a field is ``section.name``
(``controller.lam``). Overrides (``--set``, sweep grids, the API) name a field by
its path or by its name alone where that is unambiguous (``lam``), and a few
names the flat configs of earlier versions used are kept
(:attr:`Scenario.renamed <nacjax.scenario.scenario.Scenario.renamed>`:
``update_steps`` is ``update.steps``), so recorded ``config.json`` files still load.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from functools import cache, lru_cache

import numpy as np

from nacjax.scenario.common import ConfigError
from nacjax.storage import flatten


def sections(config) -> dict:
    """``{name: section}`` of a scenario config (or the defaults of its class)."""
    if isinstance(config, type):
        config = _defaults(config)
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


@cache
def _defaults(cls):
    return cls()


def paths(config) -> list[str]:
    """Every field's dotted path, section by section."""
    return [f"{s}.{f.name}" for s, sec in sections(config).items() for f in dataclasses.fields(sec)]


def get(config, path: str):
    section, name = path.split(".", 1)
    return getattr(getattr(config, section), name)


def resolve(config, name: str) -> str:
    """The dotted path ``name`` stands for (a path, a renamed flat name or a field's
    name where only one section has it); unknown or ambiguous names are refused."""
    known = paths(config)
    if name in known:
        return name
    renamed = getattr(type(config), "renamed", {})
    if name in renamed:
        return renamed[name]
    matches = [p for p in known if p.split(".", 1)[1] == name]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise ConfigError(f"{config.name}: {name!r} is ambiguous, say which: {', '.join(matches)}")
    raise ConfigError(f"unknown field(s) [{name!r}] for {config.name}; known: {', '.join(known)}")


def _coerce(section_cls, path: str, value):
    name = path.split(".", 1)[1]
    hint = typing.get_type_hints(section_cls)[name]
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
        raise ConfigError(f"{path}: cannot read {value!r} as {hint}") from None
    return value


def with_overrides(config, overrides: dict):
    """``config`` with ``overrides`` applied: field (path or name) -> value, strings
    parsed; nested dicts (``{'run': {'duration_s': 4}}``) are read as paths.

    Unknown names are refused with the list of known paths; the result is checked
    (every section, then the scenario) as a new config is.
    """
    per_section: dict = {}
    for name, value in flatten(overrides).items():
        path = resolve(config, name)
        section, field = path.split(".", 1)
        cls = type(getattr(config, section))
        per_section.setdefault(section, {})[field] = _coerce(cls, path, value)
    new = {s: dataclasses.replace(getattr(config, s), **f) for s, f in per_section.items()}
    return dataclasses.replace(config, **new)


def parse_set(items: list[str]) -> dict:
    """``['a=1', 'b.c=x']`` -> ``{'a': '1', 'b.c': 'x'}`` (values parsed by the config)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set needs NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _traced_in(section_cls) -> frozenset[str]:
    """Fields of a section class declared traced in it or a base class (a subclass
    that changes a default, ``P: float = 1e-4``, keeps the field traced)."""
    return frozenset(
        name
        for klass in section_cls.__mro__
        for name, f in getattr(klass, "__dataclass_fields__", {}).items()
        if f.metadata.get("traced")
    )


def _declared(section_cls, name: str) -> dict:
    """The ``traced`` metadata of field ``name`` as the most derived class declaring it
    traced has it (``{}`` for a static field)."""
    for klass in section_cls.__mro__:
        f = getattr(klass, "__dataclass_fields__", {}).get(name)
        if f is not None and f.metadata.get("traced"):
            return dict(f.metadata)
    return {}


def per_joint_field(config, path: str) -> bool:
    """Whether the config holds ``path`` per joint (a tuple) rather than as one number."""
    section, name = path.split(".", 1)
    hint = typing.get_type_hints(type(sections(config)[section]))[name]
    return typing.get_origin(hint) is tuple


def _traced_names(section) -> list[str]:
    traced = _traced_in(type(section))
    return [f.name for f in dataclasses.fields(section) if f.name in traced]


def leaves(config) -> dict[str, str]:
    """``{path: leaf}`` of the traced fields declared with the leaf of the traced inputs
    that holds their value (``controller.lam`` -> ``'inputs.gains.adaptive.lam'``; not
    those whose leaf holds a function of their section, ``traced(lower=...)``)."""
    return {p: at for p, (at, lower) in lowered(config).items() if lower is None}


def lowered(config) -> dict[str, tuple]:
    """``{path: (leaf, lower)}`` of every traced field declared with its leaf: ``lower``
    is ``None`` where the leaf holds the field's value, else ``lower(section)`` gives
    the leaf's value (:func:`~nacjax.scenario.common.traced`)."""
    out = {}
    for s, sec in sections(config).items():
        for name in _traced_names(sec):
            meta = _declared(type(sec), name)
            if meta.get("at"):
                out[f"{s}.{name}"] = (meta["at"], meta.get("lower"))
    return out


def tunable(config) -> tuple[str, ...]:
    """The paths of the fields declared tunable by gradient, section by section."""
    return tuple(
        f"{s}.{name}"
        for s, sec in sections(config).items()
        for name in _traced_names(sec)
        if _declared(type(sec), name).get("tune")
    )


def traced_fields(config) -> frozenset[str]:
    """Dotted paths of the traced fields of a scenario config (or class)."""
    return frozenset(
        f"{s}.{name}" for s, sec in sections(config).items() for name in _traced_in(type(sec))
    )


def static_key(config) -> tuple:
    """The config's static fields as a hashable ``((path, value), ...)`` (configs with
    equal keys share one compiled program), and what the config derives from traced
    values that shapes the program (``config.static_extras()``: a reality gap or none)."""
    extras = getattr(config, "static_extras", tuple)()
    items = (_static_items(s, sec) for s, sec in sections(config).items())
    return tuple(item for part in items for item in part) + tuple(extras)


@lru_cache(maxsize=4096)
def _static_items(name: str, section) -> tuple:
    """``((path, value), ...)`` of a section's static fields; one per distinct section
    (a batch of thousands of configs shares a few section values)."""
    traced = _traced_in(type(section))
    return tuple(
        (f"{name}.{f.name}", getattr(section, f.name))
        for f in dataclasses.fields(section)
        if f.name not in traced
    )


def config_dict(config) -> dict:
    """``{section: {field: value}}`` (tuples as lists), as ``config.json`` holds it."""
    return {
        s: {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(sec).items()}
        for s, sec in sections(config).items()
    }
