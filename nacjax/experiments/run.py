"""``nacjax experiment NAME``: run a scenario, write its results.

Writes to ``runs/NAME/`` (or ``--out``): ``config.json`` (every field, the
deviations from the paper and why), ``metrics.json`` (every number of the
tables), ``table.md`` and PNG figures. Files are written atomically, so an
interrupted run leaves the previous results or none, never half a file.
"""

from __future__ import annotations

from pathlib import Path

from nacjax import runs
from nacjax.experiments.fields import config_dict, with_overrides
from nacjax.experiments.registry import REGISTRY


def get_config(
    name: str,
    overrides: dict | None = None,
    model: str | Path | None = None,
    network: str | Path | None = None,
):
    """The config of scenario ``name``: on ``model`` (an MJCF of your own, see
    :meth:`Scenario.on_model`) with ``network`` (a checkpoint) where given, then
    ``overrides`` (field path or name -> value)."""
    if name not in REGISTRY:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(REGISTRY)}")
    config = REGISTRY[name].config()
    if model is not None:
        config = config.on_model(model)
    if network is not None:
        config = with_overrides(config, {"controller.network": str(network)})
    return with_overrides(config, overrides or {})


def run_experiment(
    name: str,
    out: str | Path | None = None,
    overrides=None,
    progress=True,
    model: str | Path | None = None,
    network: str | Path | None = None,
    force: bool = False,
):
    """Run scenario ``name`` (on ``model`` with ``network``, with field ``overrides``)
    and write its results to ``out`` (a folder with finished results only with
    ``force``). Returns the metrics; ``metrics['warnings']`` (where present) says
    what makes the numbers mean less than they seem."""
    config = get_config(name, overrides, model=model, network=network)
    config.preflight()
    settings = {"scenario": name, "config": config_dict(config)}
    run = runs.start(
        Path("runs") / name if out is None else out,
        settings,
        what="experiment",
        finished="metrics.json",
        force=force,
        progress=progress,
    )
    deviations = {"deviations_from_paper": REGISTRY[name].deviations}
    run.write_json("config.json", {**settings, **deviations, **runs.provenance()})
    metrics, lines = REGISTRY[name].protocol(config, run.out, progress)
    warnings = config.warnings() + metrics.pop("warnings", [])
    if warnings:
        metrics["warnings"] = warnings
        lines += ["", *(f"Warning: {w}" for w in warnings)]
    run.write_text("table.md", "\n".join(lines) + "\n")
    return run.finish("metrics.json", metrics, stamp=False)
