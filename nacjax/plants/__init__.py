"""MJX flexible-joint plants: loading, the drive, friction models, variations, stepping."""

from nacjax.plants.drive import Drive, DriveState, drive, drive_as_dict, ideal_drive
from nacjax.plants.friction import (
    FrictionParams,
    friction_torque,
    no_friction,
    stribeck,
    viscous_coulomb,
)
from nacjax.plants.model import (
    ModelError,
    Plant,
    asset_path,
    baxter,
    check_flexible_joint_model,
    load_mjmodel,
    load_plant,
    pendulum,
    velocity_gain_bound,
)
from nacjax.plants.step import Measurement, PlantState, model_at, observe, reset, rollout, step
from nacjax.plants.variation import (
    Variation,
    batch_size,
    nominal,
    payload_at,
    randomize,
    stack,
)

__all__ = [
    "Drive",
    "DriveState",
    "drive",
    "drive_as_dict",
    "ideal_drive",
    "FrictionParams",
    "Measurement",
    "ModelError",
    "Plant",
    "PlantState",
    "Variation",
    "asset_path",
    "batch_size",
    "baxter",
    "check_flexible_joint_model",
    "friction_torque",
    "load_mjmodel",
    "load_plant",
    "model_at",
    "no_friction",
    "nominal",
    "observe",
    "payload_at",
    "pendulum",
    "velocity_gain_bound",
    "randomize",
    "reset",
    "rollout",
    "stack",
    "step",
    "stribeck",
    "viscous_coulomb",
]
