"""Every scenario by name, as MuJoCo Playground registers environments: the config
class (its defaults; a variant is its base scenario and the values it changes,
:func:`~nacjax.scenario.scenario.variant`), the protocol that runs it and writes its
results, and the ways its defaults differ from the paper.

The packages that define scenarios register them when imported; :func:`registered`
imports the shipped ones (:data:`SHIPPED`) first, so that the layer below them finds
every scenario without importing them itself.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable

from nacjax.scenario.scenario import Scenario

# the packages whose import registers the shipped scenarios
SHIPPED = ("nacjax.experiments", "nacjax.compare")


@dataclasses.dataclass(frozen=True)
class Registration:
    """``config``: the scenario class; ``protocol(config, out) ->``
    :class:`~nacjax.scenario.results.ProtocolResult` (progress lines as
    :mod:`nacjax.progress` says); ``deviations``: field(s) -> why the default is not the
    paper's."""

    config: type[Scenario]
    protocol: Callable
    deviations: dict


REGISTRY: dict[str, Registration] = {}


def register(config: type[Scenario], protocol: Callable, deviations: dict) -> None:
    """Make scenario ``config.name`` known to ``nacjax experiment``, sweeps and the API."""
    if config.name in REGISTRY:
        raise ValueError(f"scenario {config.name!r} is registered already")
    REGISTRY[config.name] = Registration(config, protocol, deviations)


def registered() -> dict[str, Registration]:
    """Every registered scenario, the shipped ones among them."""
    for package in SHIPPED:
        importlib.import_module(package)
    return REGISTRY
