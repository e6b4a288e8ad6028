"""Flexible-joint plants: loading, the drive, friction models, variations, stepping (MJX,
or MuJoCo C on the CPU)."""

from nacjax.plants.drive import Drive, DriveState, drive, drive_as_dict, ideal_drive
from nacjax.plants.friction import (
    FrictionParams,
    friction_torque,
    no_friction,
    stribeck,
    viscous_coulomb,
)
from nacjax.plants.linear import joint_loops
from nacjax.plants.model import (
    BAXTER_DRIVES,
    ModelAdjusted,
    ModelError,
    Plant,
    asset_path,
    baxter,
    check_flexible_joint_model,
    load_mjmodel,
    load_plant,
    pendulum,
)
from nacjax.plants.mujoco_c import PHYSICS, with_physics
from nacjax.plants.registry import PLANTS
from nacjax.plants.step import (
    Measurement,
    PlantState,
    mass_matrix,
    model_at,
    observe,
    reset,
    rollout,
    step,
)
from nacjax.plants.variation import (
    Variation,
    batch_size,
    nominal,
    payload_at,
    randomize,
    stack,
)

__all__ = [
    "BAXTER_DRIVES",
    "Drive",
    "DriveState",
    "drive",
    "drive_as_dict",
    "ideal_drive",
    "FrictionParams",
    "PHYSICS",
    "PLANTS",
    "Measurement",
    "ModelAdjusted",
    "ModelError",
    "Plant",
    "PlantState",
    "Variation",
    "asset_path",
    "batch_size",
    "baxter",
    "check_flexible_joint_model",
    "friction_torque",
    "joint_loops",
    "load_mjmodel",
    "load_plant",
    "mass_matrix",
    "model_at",
    "no_friction",
    "nominal",
    "observe",
    "payload_at",
    "pendulum",
    "randomize",
    "reset",
    "rollout",
    "stack",
    "step",
    "stribeck",
    "viscous_coulomb",
    "with_physics",
]
