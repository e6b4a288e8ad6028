"""What a scenario builds: its plant, its network and the controller, and the check
before anything compiles that they fit together (:func:`preflight`)."""

from __future__ import annotations

import jax
import numpy as np

from nacjax import controllers, networks, plants, references
from nacjax.identification import params as identification
from nacjax.plants import mujoco_c
from nacjax.scenario import rate_check
from nacjax.scenario.common import ConfigError, load_network


def physics_for(physics: str, plant, gapped: bool = False) -> str:
    """``run.physics`` resolved for ``plant``: ``'auto'`` is MuJoCo C (``'c'``) on a CPU
    (the faster path there) where it can step the plant (a drive needs the compiled
    tick; a reality gap, ``gapped``, MJX), else ``'mjx'``."""
    if physics != "auto":
        return physics
    if jax.default_backend() != "cpu" or gapped:
        return "mjx"
    return "c" if plant.drive is None or mujoco_c.runs_drive() else "mjx"


def identified(config, plant) -> dict:
    """The values of ``plant.identified`` for ``plant`` (``{}``: none given)."""
    if not config.plant.identified:
        return {}
    try:
        return identification.load_identified(config.plant.identified, plant)
    except ValueError as err:
        raise ConfigError(f"plant.identified: {err}") from None


def make_plant(config) -> plants.Plant:
    """The plant at the control rate: ``plant.model`` if given, else the scenario's,
    with the values of ``plant.identified`` where given, stepped by ``run.physics``."""
    if not config.plant.model:
        plant = config.shipped_plant()
    else:
        plant = plants.load_plant(config.plant.model, control_dt=1.0 / config.run.control_hz)
    plant = identification.plant_with(plant, identified(config, plant))
    try:
        gapped = getattr(config.plant, "gapped", False)
        physics = physics_for(config.run.physics, plant, gapped)
        if gapped and physics == "c":
            raise ValueError(
                "the MuJoCo C path does not run a reality gap (plant.gap): "
                "--set run.physics=mjx (or auto)"
            )
        return plants.with_physics(plant, physics)
    except ValueError as err:
        raise ConfigError(f"{config.name}: run.physics: {err}") from None


def identified_variation(config, plant) -> plants.Variation:
    """The scenario's variation, with ``plant.identified``'s friction (on a plant
    without a drive) and payload on top."""
    return identification.variation_with(plant, config.variation(plant), identified(config, plant))


def network_and_params(config, plant=None):
    """``(network, params)`` of the adaptive controller (``None, None`` for PD):
    ``controller.network`` loaded, or for ``'exact'`` the exact model of ``plant``
    (default: the config's plant), for ``'nominal-model'`` its Christoffel form."""
    c = config.controller
    if c.kind != "adaptive":
        return None, None
    if c.network == networks.EXACT:
        return networks.exact_model(config.make_plant() if plant is None else plant)
    if c.network == networks.NOMINAL:
        return networks.nominal_model(config.make_plant() if plant is None else plant)
    if c.network in networks.RIGID_BODIES:
        try:
            return networks.rigid_body_model(
                config.make_plant() if plant is None else plant,
                friction=c.network != networks.RIGID_BODY,
                springs=c.network == networks.RIGID_BODY_PLUS,
            )
        except ValueError as err:
            raise ConfigError(f"{config.name}: controller.network: {err}") from None
    if not c.network:
        raise ConfigError(
            f"{config.name}: the adaptive controller needs controller.network (--network: "
            "a checkpoint of nacjax train --model MODEL)"
        )
    return load_network(c.network)


def supervisor(config) -> tuple[float, int] | None:
    """``(error_bound, limit_ticks)`` of the supervisor, or ``None`` (off)."""
    c = config.controller
    if not c.supervisor:
        return None
    return c.supervisor_bound, max(1, round(c.supervisor_limit_s * config.run.control_hz))


def make_controller(config, plant):
    """The guarded controller of ``config`` on ``plant``
    (:func:`~nacjax.controllers.make_controller`)."""
    net, _ = config.network_and_params(plant)
    n_net = getattr(getattr(net, "config", None), "n_joints", None)  # None: a custom one
    if n_net is not None and n_net != plant.n_joints:
        raise ConfigError(
            f"{config.name}: network {config.controller.network!r} is for "
            f"{n_net} joint(s), the plant {plant.path} has {plant.n_joints}; "
            f"train one for it: nacjax train --model {plant.path} --out DIR, then "
            "--network DIR"
        )
    return controllers.make_controller(
        net,
        kind=config.controller.kind,
        switching=config.controller.switching,
        adaptation=config.law.config(),
        plant=plant,
        form=config.controller.form,
        supervisor=config.supervisor(),
    )


def preflight(config):
    """Build the plant, controller and one rollout's inputs, and check that they fit
    together (network and plant, reference and joint range, payload and model), so
    that a bad combination is one message before anything compiles. Returns the plant."""
    plant = config.make_plant()
    config.make_controller(plant)
    rate_check.check(config, plant)
    try:
        config.traced_inputs(plant)
    except ValueError as err:
        if "no payload body" in str(err):
            raise ConfigError(
                f"{config.name}: {plant.path} has no body named 'payload' for "
                f"plant.payload_kg = {config.plant.payload_kg}: add "
                '<body name="payload" pos="…"/> at the tip of the last link, or run '
                "without one: --set plant.payload_kg=0"
            ) from None
        raise
    check_reference_range(config, plant)
    return plant


def check_reference_range(config, plant) -> None:
    """Refuse a reference that leaves the plant's joint range."""
    ref = config.make_reference(plant)
    t = np.arange(0.0, config.run.duration_s, 1.0 / config.run.metric_hz)
    q = np.asarray(references.at_times(ref, t).q)
    lo, hi = np.asarray(plant.joint_range).T
    outside = np.flatnonzero(((q < lo - 1e-6) | (q > hi + 1e-6)).any(0))
    if outside.size:
        names = ", ".join(plant.joint_names[j] for j in outside)
        raise ConfigError(
            f"{config.name}: the reference leaves the joint range of {names} "
            f"({plant.path}); choose a smaller reference (reference.*)"
        )
