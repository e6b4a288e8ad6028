"""The plant parameters ``nacjax identify`` can fit, and where each lives.

Every parameter is an absolute value in SI units: a vector ``(n,)`` per joint, or a
number (``payload_kg``, ``gravity_ff``).

==================  ==========  ==================================================
name                unit        where
==================  ==========  ==================================================
``damping``         N·m·s/rad   MuJoCo's joint damping (``dof_damping``)
``stiffness``       N·m/rad     the spring (the position actuator's ``kp``)
``viscous``         N·m·s/rad   joint friction, viscous (the drive's losses where
                                the plant has a drive, else the variation's friction)
``coulomb``         N·m         joint friction, Coulomb level (likewise)
``payload_kg``      kg          the mass on the payload body, from t = 0
``servo_tau``       s           drive: the motor servo's time constant
``servo_ki``        1/s         drive: the servo's integral gain
``spring_damping``  N·m·s/rad   drive: damping across the spring
``rate_limit``      rad/s       drive: the setpoint's speed limit
``gravity_ff``      1           drive: weight of the gravity feedforward
==================  ==========  ==================================================

``damping`` and ``viscous`` are the same physics (a torque ``−b θ̇``; MuJoCo takes the
first implicitly, nacjax applies the second explicitly): fit one of them, not both.
:func:`apply` writes values into a ``(Plant, Variation)`` as traced data, so a
rollout is a differentiable function of them.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from nacjax import plants


@dataclasses.dataclass(frozen=True)
class Spec:
    """``unit``; ``per_joint``; ``scale``: the typical size that normalises the
    optimiser's coordinate where the starting value is 0; ``drive``: needs a drive."""

    unit: str
    per_joint: bool = True
    scale: float = 0.1
    drive: bool = False


PARAMS = {
    "damping": Spec("N·m·s/rad"),
    "stiffness": Spec("N·m/rad", scale=1.0),
    "viscous": Spec("N·m·s/rad"),
    "coulomb": Spec("N·m"),
    "payload_kg": Spec("kg", per_joint=False, scale=1.0),
    "servo_tau": Spec("s", scale=0.01, drive=True),
    "servo_ki": Spec("1/s", scale=1.0, drive=True),
    "spring_damping": Spec("N·m·s/rad", drive=True),
    "rate_limit": Spec("rad/s", scale=1.0, drive=True),
    "gravity_ff": Spec("1", per_joint=False, scale=1.0, drive=True),
}
DRIVE_FIELDS = ("servo_tau", "servo_ki", "spring_damping", "rate_limit", "gravity_ff")


def check_names(names, plant: plants.Plant) -> tuple[str, ...]:
    """``names`` as a tuple, each one that ``plant`` has, or one ``ValueError``."""
    names = tuple(names)
    if not names:
        raise ValueError(f"name at least one parameter to identify: {', '.join(PARAMS)}")
    for name in names:
        if name not in PARAMS:
            raise ValueError(f"unknown parameter {name!r}; identifiable: {', '.join(PARAMS)}")
        if names.count(name) > 1:
            raise ValueError(f"{name} is named twice")
        if PARAMS[name].drive and plant.drive is None:
            raise ValueError(
                f"{name} is a parameter of the command path, and {plant.path} runs without one "
                "(eq. 1); plant parameters: damping, stiffness, viscous, coulomb, payload_kg"
            )
        if name == "payload_kg" and plant.payload_body < 0:
            raise ValueError(f'payload_kg: {plant.path} has no body named "payload"')
    if {"damping", "viscous"} <= set(names):
        raise ValueError(
            "damping and viscous are the same torque (-b θ̇) and cannot be told apart: fit one"
        )
    return names


def _dofs(plant: plants.Plant) -> np.ndarray:
    # every joint is a hinge or slide with its actuator, in joint order
    # (plants.check_flexible_joint_model): joint i is degree of freedom i
    return np.arange(plant.n_joints)


def _friction(variation: plants.Variation) -> plants.FrictionParams:
    return variation.drive.losses if variation.drive is not None else variation.friction_before


def read(plant: plants.Plant, variation: plants.Variation, names) -> dict[str, jnp.ndarray]:
    """The current value of each of ``names`` (``(n,)`` or a number)."""
    out = {}
    for name in names:
        if name == "damping":
            out[name] = plant.model.dof_damping[_dofs(plant)]
        elif name == "stiffness":
            out[name] = plant.stiffness * variation.stiffness_scale
        elif name in ("viscous", "coulomb"):
            out[name] = getattr(_friction(variation), name)
        elif name == "payload_kg":
            out[name] = jnp.asarray(plants.payload_at(variation, 0.0))
        else:
            out[name] = getattr(variation.drive, name)
    return {k: jnp.asarray(v, jnp.float32) for k, v in out.items()}


def apply(plant: plants.Plant, variation: plants.Variation, values: dict):
    """``(plant, variation)`` with ``values`` (a dict of :data:`PARAMS` names) written in;
    traced-friendly, so a rollout of the result is differentiable in ``values``."""
    model, stiffness = plant.model, plant.stiffness
    v = variation
    if "damping" in values:
        model = model.replace(dof_damping=model.dof_damping.at[_dofs(plant)].set(values["damping"]))
    if "stiffness" in values:
        stiffness = values["stiffness"] / v.stiffness_scale
    friction = {k: values[k] for k in ("viscous", "coulomb") if k in values}
    if friction:
        f = _friction(v)
        coulomb = friction.get("coulomb", f.coulomb)
        f = f.replace(
            viscous=friction.get("viscous", f.viscous),
            coulomb=coulomb,
            static=jnp.maximum(f.static - f.coulomb + coulomb, coulomb),
        )
        if v.drive is not None:
            v = v.replace(drive=v.drive.replace(losses=f))
        else:
            v = v.replace(friction_before=f, friction_after=f)
    if "payload_kg" in values:
        v = v.replace(payload_mass=jnp.asarray(values["payload_kg"]), payload_time=jnp.float32(0.0))
    drive = {k: values[k] for k in DRIVE_FIELDS if k in values}
    if drive:
        v = v.replace(drive=v.drive.replace(**drive))
    return plant.replace(model=model, stiffness=stiffness), v


def as_json(values: dict, n_joints: int) -> dict:
    """Values as JSON numbers: a list per joint, or one number for a one-joint plant."""
    out = {}
    for k, x in values.items():
        x = np.asarray(x, dtype=np.float64)
        out[k] = (
            float(x.reshape(-1)[0]) if x.size == 1 and n_joints == 1 or x.ndim == 0 else x.tolist()
        )
    return out


def from_json(spec: dict, plant: plants.Plant, source: str = "identified.json") -> dict:
    """Checked values of an ``identified.json`` for ``plant`` (arrays of the right shape)."""
    if not isinstance(spec, dict):
        raise ValueError(f"{source}: expected an object of parameter -> value")
    names = check_names(tuple(spec), plant)
    out = {}
    n = plant.n_joints
    for name in names:
        x = np.asarray(spec[name], dtype=np.float32)
        want = (n,) if PARAMS[name].per_joint else ()
        if PARAMS[name].per_joint and x.ndim == 0:
            x = np.full((n,), x, np.float32)
        if x.shape != want or not np.all(np.isfinite(x) | (name == "rate_limit")):
            raise ValueError(f"{source}: {name} must be finite of shape {want}, got {x.tolist()}")
        if np.any(x < 0) or (name == "stiffness" and np.any(x <= 0)):
            raise ValueError(f"{source}: {name} must be >= 0 (stiffness > 0), got {x.tolist()}")
        out[name] = jnp.asarray(x)
    return out


def load_identified(path, plant: plants.Plant) -> dict:
    """The checked values of an ``identified.json`` file for ``plant``."""
    import json
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"identified values not found: {path}")
    try:
        spec = json.loads(path.read_text())
    except ValueError as err:
        raise ValueError(f"{path}: not JSON ({err})") from None
    return from_json(spec, plant, str(path))


def plant_with(plant: plants.Plant, values: dict) -> plants.Plant:
    """``plant`` with the identified values that belong to it: ``damping``,
    ``stiffness``, and where it has a drive, the drive's fields and losses (``viscous``,
    ``coulomb``), each replaced."""
    if not values:
        return plant
    base = plants.nominal(plant)
    kept = {k: v for k, v in values.items() if k != "payload_kg"}
    if plant.drive is None:
        kept = {k: v for k, v in kept.items() if k not in ("viscous", "coulomb")}
    p, v = apply(plant, base, kept)
    return p.replace(drive=v.drive)


def variation_with(plant: plants.Plant, variation: plants.Variation, values: dict):
    """A scenario's ``variation`` with the identified values that belong to it, on top of
    the scenario's own: a plant without a drive gets the identified ``viscous`` and
    ``coulomb`` added to the scenario's friction (before and after its switch), and
    ``payload_kg`` is a mass on the payload body from t = 0, added to the scenario's."""
    v = variation
    if plant.drive is None and ("viscous" in values or "coulomb" in values):
        n = plant.n_joints
        b = values.get("viscous", jnp.zeros(n))
        c = values.get("coulomb", jnp.zeros(n))

        def add(f):
            return f.replace(viscous=f.viscous + b, coulomb=f.coulomb + c, static=f.static + c)

        v = v.replace(friction_before=add(v.friction_before), friction_after=add(v.friction_after))
    if "payload_kg" in values:
        m = jnp.asarray(values["payload_kg"], jnp.float32)
        times = jnp.atleast_1d(v.payload_time)
        masses = jnp.atleast_1d(v.payload_mass)
        v = v.replace(
            payload_time=jnp.concatenate([jnp.zeros(1), times]),
            payload_mass=jnp.concatenate([m[None], masses + m]),
        )
    return v
