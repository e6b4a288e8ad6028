"""A scenario on an MJCF of one's own (:func:`on_model`): the scenario's gains carried
over to the arm's joints and capped where its sampled loop would go unstable."""

from __future__ import annotations

import numpy as np

from nacjax import networks, plants
from nacjax.adaptation import sampled
from nacjax.networks.rigid_body import gravity_compensated
from nacjax.scenario import rate_check
from nacjax.scenario.fields import with_overrides


def velocity_gain_caps(config, own, dt: float) -> dict[str, float]:
    """``{field: cap}`` of the velocity gains (the adaptive ``ks``, PD's ``k2``): half
    the gain at which the sampled loop of ``own`` goes unstable with the scenario's
    ``Λ`` (the median on every joint) or PD's ``k1 / k2``."""
    loops = plants.joint_loops(own)
    lam = np.median(np.asarray(config.controller.lam, np.float64))
    caps = {"ks": 0.5 * sampled.largest_feedback_gain(loops, dt, lam)}
    k2 = np.median(config.controller.k2)
    if k2 > 0:
        pd_lam = np.median(config.controller.k1) / k2
        caps["k2"] = 0.5 * sampled.largest_feedback_gain(loops, dt, pd_lam)
    return caps


def on_model(config, path):
    """``config`` on an MJCF of your own: ``plant.model = path``, the ideal drive where
    the scenario has a drive, and gains for its joints. A per-joint gain (the paper's
    seven for Baxter) becomes its median on every joint, whatever this arm's joint
    count; then the velocity gains (PD's ``k2``, the adaptive ``ks``) are capped per
    joint at half the gain at which the sampled loop goes unstable with the scenario's
    ``Λ`` (:mod:`nacjax.scenario.rate_check`: a light link on a stiff spring at 100 Hz
    cannot take the paper's K₂ = 0.1; a servo's damping raises the bound). An arm with
    a lightly damped joint mode runs the desired-compensation form
    (:data:`~nacjax.scenario.rate_check.LIGHT_DAMPING`), and the supervisor is on
    (``controller.supervisor``: PD takes over before the adaptive controller runs
    away). ``--set`` after this sets any of them."""
    dt = 1.0 / config.run.control_hz
    own = plants.load_plant(path, control_dt=dt)
    n = own.n_joints
    caps = velocity_gain_caps(config, own, dt)
    overrides = {"plant.model": str(path), "controller.supervisor": True}
    if config.plant.has_drive:
        overrides["plant.drive"] = "ideal"
    if config.controller.form == "paper" and rate_check.lightly_damped(own):
        overrides["controller.form"] = "desired"
    for f in ("lam", "ks", "k1", "k2"):
        # per-joint values are the scenario arm's joints': their median on every joint
        # of this one, whatever its joint count (Baxter's seven are not a 7-DOF arm's)
        v = np.asarray(getattr(config.controller, f), np.float64)
        v = np.full(n, np.median(v))
        if f in caps:
            v = np.minimum(v, caps[f])
        overrides[f"controller.{f}"] = tuple(float(x) for x in v)
    return with_overrides(config, overrides)


# nacjax's recommended controller on an arm without a network of its own (``rigid-plus``
# of nacjax compare: Slotine-Li's regressor on the MJCF's inertial parameters, each
# joint's friction and spring error adapted; its law at Slotine-Li's rate)
RIGID_PLUS = {
    "controller.network": networks.RIGID_BODY_PLUS,
    "law.base": "gradient",
    "law.modifications": "tail_gain",
    "law.P": 20.0,
    "law.P_tail": 20.0,
}


def without_network(config, path):
    """``config`` on an arm given no network: nacjax's ``rigid-plus``
    (:data:`RIGID_PLUS`) where the arm's protocol learns no regressor online and the
    rigid-body regressor applies (no gravity compensation,
    :func:`~nacjax.networks.rigid_body.gravity_compensated`); else ``config`` as it is
    (its network is then checked against the arm, and the error says to train one)."""
    if config.controller.kind != "adaptive" or (
        config.slow_loop and config.schedule.online_learning
    ):
        return config
    if gravity_compensated(plants.load_plant(path).model):
        return config
    return with_overrides(config, RIGID_PLUS)
