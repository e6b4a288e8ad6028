"""The plant's conditions and their random draws, written once.

A condition is a change of the plant that the controller's models, the network's data
and the drive's feedforward do not know: a payload at the gripper from some time, the
joint friction scaled from some time, every spring scaled, a reality gap (every link's
mass, centre of mass and inertia scaled by factors drawn from a seed). Three layers,
each a pure function:

- **as fields** (:func:`payload`, :func:`friction`, :func:`springs`, :func:`gap`): the
  overrides of a scenario's plant section, which the comparison's conditions are made
  of;
- **drawn** (:func:`draw`, :func:`draw_spread`): the same overrides with values drawn
  from a seed, for training ensembles and tuning trajectories (as MuJoCo Playground's
  ``domain_randomize`` draws a batch of models);
- **on the plant** (:func:`plant_fields`): a Baxter plant section's conditions as the
  keyword arguments of :func:`nacjax.plants.nominal` (the traced variation).
"""

from __future__ import annotations

import numpy as np

from nacjax import plants
from nacjax.plants import inertial


def payload(kg: float, at_s: float) -> dict:
    """``kg`` at the gripper from ``at_s``."""
    return {"plant.payload_kg": kg, "plant.payload_s": at_s}


def friction(scale: float, at_s: float) -> dict:
    """The joint friction (the model's joint damping and the drive's losses) times
    ``scale`` from ``at_s``."""
    return {"plant.friction_scale": scale, "plant.friction_switch_s": at_s}


def springs(scale: float) -> dict:
    """Every spring's stiffness times ``scale``."""
    return {"plant.stiffness_scale": scale}


def gap(size: float, seed: int) -> dict:
    """Every link's mass, centre of mass and inertia scaled by factors from
    ``U(1 − size, 1 + size)``, drawn with ``seed`` (:func:`nacjax.plants.inertial.draw_gap`)."""
    return {"plant.gap": size, "plant.gap_seed": seed}


def _within(lo_hi, u: float) -> float:
    lo, hi = lo_hi
    return float(lo + (hi - lo) * u)


def draw(
    seed: int,
    known: set,
    duration_s: float,
    payload_kg=(0.0, 0.0),
    friction_scale=(1.0, 1.0),
    stiffness_scale=(1.0, 1.0),
    gap_size: float = 0.0,
) -> dict:
    """The overrides of one draw from ``seed``, for the fields a scenario has (``known``):
    the run's and the reference's seed, a payload of ``U(payload_kg)`` attached at
    ``U(0, duration_s / 2)``, the friction ``U(friction_scale)`` from the start, the
    springs ``U(stiffness_scale)``, and a reality gap of ``gap_size`` drawn with ``seed``."""
    u = np.random.default_rng(int(seed)).uniform(0.0, 1.0, 4)
    out = {"run.seed": int(seed), "reference.seed": int(seed)}
    if "plant.payload_kg" in known:
        out.update(payload(_within(payload_kg, u[0]), float(duration_s * 0.5 * u[1])))
    if "plant.friction_scale" in known:
        out.update(friction(_within(friction_scale, u[2]), 0.0))
    if "plant.stiffness_scale" in known:
        out.update(springs(_within(stiffness_scale, u[3])))
    if "plant.gap" in known and gap_size > 0:
        out.update(gap(gap_size, int(seed)))
    return out


def draw_spread(seed: int, config, known: set, payload_spread: float = 0.5) -> dict:
    """The overrides of one draw from ``seed`` around ``config``'s values: the run's seed,
    the reference (its seed where it has one, else its amplitude and frequency within
    ±30 % and ±20 %) and the payload mass (within ``±payload_spread`` where it has one)."""
    u = np.random.default_rng(int(seed)).uniform(-1.0, 1.0, 3)
    out = {"run.seed": int(seed)}
    if "reference.seed" in known:
        out["reference.seed"] = int(seed)
    elif {"reference.amplitude", "reference.frequency_hz"} <= known:
        out["reference.amplitude"] = float(config.reference.amplitude * (1.0 + 0.3 * u[0]))
        out["reference.frequency_hz"] = float(config.reference.frequency_hz * (1 + 0.2 * u[1]))
    if "plant.payload_kg" in known and config.plant.payload_kg > 0:
        out["plant.payload_kg"] = float(config.plant.payload_kg * (1.0 + payload_spread * u[2]))
    return out


def plant_fields(plant, section) -> dict:
    """A Baxter plant section's springs, friction and reality gap as keyword arguments of
    :func:`nacjax.plants.nominal`: the switch time always (a traced leaf), the friction
    after it where it changes (the extra over the model's joint damping and the drive's
    losses), the gap's factors where the section carries a gap."""
    out = {
        "stiffness_scale": section.stiffness_scale,
        "friction_switch_time": section.friction_switch_s,
    }
    if section.friction_scale != 1.0:
        more = section.friction_scale - 1.0
        damping = np.asarray(plant.model.dof_damping, np.float32)[plants.actuated_dofs(plant.model)]
        if plant.drive is not None:
            losses = plant.drive.losses
            out["friction_after"] = losses.replace(
                viscous=(losses.viscous + damping) * more,
                coulomb=losses.coulomb * more,
                static=losses.static * more,
            )
        else:
            out["friction_after"] = plants.viscous_coulomb(plant.n_joints, damping * more)
    if section.gapped:
        out["gap"] = inertial.draw_gap(
            plant.model, section.gap, section.gap_seed, keep=(plant.payload_body,)
        )
    return out
