"""``nacjax experiment NAME``: run a scenario, write its results.

Writes to ``results/NAME/`` (or ``--out``): ``config.json`` (every field, the
deviations from the paper and why), ``metrics.json`` (every number of the
tables), ``table.md`` and PNG figures. Files are written atomically, so an
interrupted run leaves the previous results or none, never half a file.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax

from nacjax.experiments.common import write_json
from nacjax.experiments.fields import config_dict, with_overrides
from nacjax.experiments.registry import REGISTRY
from nacjax.storage import machine, write_text_atomic


def get_config(name: str, overrides: dict | None = None):
    if name not in REGISTRY:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(REGISTRY)}")
    return with_overrides(REGISTRY[name].config(), overrides or {})


def run_experiment(name: str, out: str | Path | None = None, overrides=None, progress=True):
    """Run scenario ``name`` (with field ``overrides``) and write its results to ``out``."""
    config = get_config(name, overrides)
    out = Path(out) if out is not None else Path("results") / name
    out.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "config.json",
        {
            "scenario": name,
            "config": config_dict(config),
            "deviations_from_paper": REGISTRY[name].deviations,
            "jax": jax.__version__,
            "device": str(jax.devices()[0].device_kind),
            "machine": machine(),
            "date": time.strftime("%Y-%m-%d"),
        },
    )
    metrics, lines = REGISTRY[name].protocol(config, out, progress)
    write_json(out / "metrics.json", metrics)
    write_text_atomic(out / "table.md", "\n".join(lines) + "\n")
    return metrics
