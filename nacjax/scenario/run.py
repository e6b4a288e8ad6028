"""``nacjax experiment NAME``: run a scenario, write its results.

Writes to ``runs/NAME/`` (or ``--out``): ``config.json`` (every field, the
deviations from the paper and why), ``metrics.json`` (every number of the
tables), ``table.md`` and PNG figures. Files are written atomically, so an
interrupted run leaves the previous results or none, never half a file.
"""

from __future__ import annotations

from pathlib import Path

from nacjax import runs
from nacjax.progress import showing
from nacjax.scenario import own_arm, rate_check
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import config_dict, get, paths, with_overrides
from nacjax.scenario.registry import registered


def get_config(
    name: str,
    overrides: dict | None = None,
    model: str | Path | None = None,
    network: str | Path | None = None,
):
    """The config of scenario ``name``: on ``model`` (an MJCF of your own, see
    :meth:`Scenario.on_model`) with ``network`` (a checkpoint) where given (on a model
    without one, nacjax's ``rigid-plus`` where it applies,
    :func:`~nacjax.scenario.own_arm.without_network`), then ``overrides`` (field path or
    name -> value)."""
    scenarios = registered()
    if name not in scenarios:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(scenarios)}")
    config = scenarios[name].config()
    if model is not None:
        config = config.on_model(model)
        if network is None:  # nacjax's rigid-plus, where it applies
            config = own_arm.without_network(config, model)
    if network is not None:
        config = with_overrides(config, {"controller.network": str(network)})
    return with_overrides(config, overrides or {})


def deviations(name: str, config) -> dict:
    """The deviations of scenario ``name`` from the paper that apply to ``config``: those
    whose fields still hold the scenario's values (a drive or network the run replaced,
    as on a model of one's own, is not listed), plus, on a model of one's own, the line
    that says so."""
    registration = registered()[name]
    base = registration.config()
    known = set(paths(base))
    out = {}
    for key, why in registration.deviations.items():
        fields = [f.strip() for f in key.split(",")]
        if all(f not in known or get(config, f) == get(base, f) for f in fields):
            # on an arm of one's own, what was measured was measured on the scenario's arm
            out[key] = f"(as on {name}'s own arm) {why}" if config.plant.model else why
    if config.plant.model:
        out["plant.model"] = (
            f"{config.plant.model}, an arm of one's own in place of the paper's Baxter: its "
            "gains from the scenario's, capped where the sampled loop needs it "
            "(Scenario.on_model)"
        )
        light = rate_check.lightly_damped(config.make_plant())
        if light and config.controller.form == "desired" and base.controller.form == "paper":
            zeta = ", ".join(f"{k} {v:.2f}" for k, v in light.items())
            out["controller.form"] = (
                f"desired, not the paper's: the damping ratio of this arm's joint modes is "
                f"below {rate_check.LIGHT_DAMPING} ({zeta}); the paper's form feeds the "
                "measured state through the model, which on such an arm at 100 Hz loses to "
                "PD even with the exact model (studies/own_robots)"
            )
    return out


def run_experiment(
    name: str,
    out: str | Path | None = None,
    overrides=None,
    progress=True,
    model: str | Path | None = None,
    network: str | Path | None = None,
    force: bool = False,
    resume: bool = False,
):
    """Run scenario ``name`` (on ``model`` with ``network``, with field ``overrides``)
    and write its results to ``out`` (a folder with finished results only with
    ``force``; ``resume``: finish an interrupted run in ``out``, keeping the parts a
    protocol saved as it went, as the comparison's methods). Returns the :class:`~nacjax.scenario.results.ProtocolResult` as
    written: ``.metrics`` (``metrics.json``), ``.warnings`` (what makes the numbers
    mean less than they seem, also under ``metrics['warnings']``), ``.diverged``.
    ``progress``: progress lines while it runs (:mod:`nacjax.progress`)."""
    config = get_config(name, overrides, model=model, network=network)
    config.preflight()
    if not config.windows():
        raise ConfigError(
            f"{name}: run.duration_s = {config.run.duration_s:g} s holds none of the windows "
            "its tables report: make the run longer"
        )
    settings = {"scenario": name, "config": config_dict(config)}
    run = runs.start(
        Path("runs") / name if out is None else out,
        settings,
        what="experiment",
        finished="metrics.json",
        partial=("parts",),
        force=force,
        resume=resume,
        progress=progress,
        defaults={"config": config_dict(get_config(name, model=model, network=network))},
    )
    applicable = {"deviations_from_paper": deviations(name, config)}
    run.write_json("config.json", {**settings, **applicable, **runs.provenance()})
    with showing(progress):
        result = registered()[name].protocol(config, run.out)
    return result.warned_first(config.warnings()).write(run)
