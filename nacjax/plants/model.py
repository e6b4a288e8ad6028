"""Flexible-joint plants: an MJCF model whose joints are driven by springs.

A plant is an MJCF model in which every joint is a hinge (or slide) driven by one
MuJoCo ``position`` actuator (or a ``general`` one with the same affine bias). The
actuator's ``kp`` is the spring ``K`` and its control is the motor position ``θ_m``, so
MuJoCo integrates the outer-loop model of the paper,
``M(θ)θ̈ + C(θ,θ̇)θ̇ + G(θ) = K(θ_m − θ) − K_d θ̇``, the force clipped to the actuator's
``forcerange``. Two kinds of arm have this form: a **series-elastic** arm (``K`` the
spring, ``K_d = 0``: the paper's Baxter) and a **rigid arm under a joint position servo**
(``K = K_p``, ``K_d`` the servo's velocity gain ``kv``, usually a torque limit: the arms
of MuJoCo Menagerie, the paper's Discussion). :attr:`Plant.kind` names which.

A file MJX cannot take as it is gets the nearest setting it can, each change said once
as a :class:`ModelAdjusted` warning: the ``implicit`` integrator becomes
``implicitfast``; an actuator on a tendon, site or body (a gripper's) is left out, and
joints without an actuator are held at their pose in the file. An actuator on a joint
that is not a position servo (a motor) is refused by name.

:class:`Plant` holds the MJX model and the facts the controller needs (spring
stiffness, joint and velocity limits); sizes are static fields, arrays are leaves.
"""

from __future__ import annotations

import importlib.resources
import math
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from nacjax._mjx import mjx
from nacjax.plants.drive import Drive, drive_from_json


class ModelError(ValueError):
    """The MJCF file cannot be used as a flexible-joint plant."""


class ModelAdjusted(UserWarning):
    """An MJCF setting nacjax cannot run was replaced by the nearest one it can."""


_SAID: set[tuple[str, str]] = set()  # the adjustments already said


def asset_path(name: str) -> Path:
    """Path of a file or folder shipped with nacjax (``'baxter_left_arm.xml'``,
    ``'networks'``): in the installed package, else in the checkout's ``assets/``."""
    try:
        shipped = importlib.resources.files("nacjax.assets") / name
        if shipped.is_file() or shipped.is_dir():
            return Path(str(shipped))
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "assets" / name


@struct.dataclass
class Plant:
    """An MJX flexible-joint plant.

    Attributes:
      model: the MJX model (``mjx.Model``).
      stiffness: ``(n,)`` spring stiffness ``K`` of each joint, N·m/rad (actuator ``kp``).
      servo_damping: ``(n,)`` the actuator's velocity gain ``K_d``, N·m·s/rad (``kv``;
        0 for a series-elastic joint).
      torque_range: ``(n, 2)`` the actuator's force range, N·m (``±inf`` where unlimited).
      joint_range: ``(n, 2)`` joint position limits, rad (``±inf`` where unlimited).
      velocity_limit: ``(n,)`` joint velocity limits, rad/s (``inf`` where not given).
      payload_radius: radius of the payload sphere (its inertia), m.
      n_substeps: physics steps per control tick (zero-order hold of ``θ_m``).
      timestep: physics step, s.
      payload_body: body id of the payload (``-1``: the model has none).
      joint_names: names of the ``n`` driven joints, in actuator order.
      path: the MJCF file the plant was built from.
      payload_name: the name of the payload body (kept apart when static bodies fuse).
      physics: what steps it, ``'mjx'`` (differentiable, any device) or ``'c'``
        (MuJoCo C through a callback, the CPU's faster path; :mod:`nacjax.plants.mujoco_c`).
      drive: the command path between ``θ_m`` and the spring that a rollout gets by
        default (``None``: none, eq. 1; a :class:`~nacjax.plants.Variation` may carry
        another).
    """

    model: mjx.Model
    stiffness: jnp.ndarray
    servo_damping: jnp.ndarray
    torque_range: jnp.ndarray
    joint_range: jnp.ndarray
    velocity_limit: jnp.ndarray
    payload_radius: jnp.ndarray
    drive: Drive | None
    n_substeps: int = struct.field(pytree_node=False)
    timestep: float = struct.field(pytree_node=False)
    payload_body: int = struct.field(pytree_node=False)
    joint_names: tuple[str, ...] = struct.field(pytree_node=False)
    path: str = struct.field(pytree_node=False)
    payload_name: str = struct.field(pytree_node=False)
    physics: str = struct.field(pytree_node=False, default="mjx")

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def kind(self) -> str:
        """``'servo'`` (a rigid arm under a joint position servo: a velocity gain or a
        torque limit on some actuator) or ``'elastic'`` (springs alone, eq. 1)."""
        damped = bool(np.any(np.asarray(self.servo_damping) > 0))
        limited = bool(np.any(np.isfinite(np.asarray(self.torque_range))))
        return "servo" if damped or limited else "elastic"

    @property
    def control_dt(self) -> float:
        """Control period, s (``n_substeps * timestep``)."""
        return self.n_substeps * self.timestep


def load_mjmodel(path: str | Path, keep: str | None = "payload") -> mujoco.MjModel:
    """Load an MJCF file as a MuJoCo model, with a readable error on failure.

    Bodies without joints are merged into their parents (MuJoCo's ``fusestatic``),
    except ``keep`` (the payload body, whose mass the plant sets at run time): the
    same dynamics (to float64 rounding) with fewer bodies, so fewer kinematic levels
    to trace, compile and run (Baxter's 24 bodies become 9). ``keep=None``: none kept
    apart.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ModelError(f"cannot load MJCF {path}: {err}") from None
    notes = _conform(spec, path)
    try:
        m = _fuse_static(spec, keep)
    except ValueError as err:
        done = f" (after: {'; '.join(notes)})" if notes else ""
        raise ModelError(f"cannot load MJCF {path}{done}: {err}") from None
    for note in notes:
        if (str(path), note) not in _SAID:  # once per file and process
            _SAID.add((str(path), note))
            warnings.warn(f"{path}: {note}", ModelAdjusted, stacklevel=2)
    return m


def _servo_form(trntype, gaintype, biastype, gainprm, biasprm) -> bool:
    """Whether an actuator's fields are a joint's ``kp (u − θ) − kv θ̇`` (``position``, or
    ``general`` alike), for a model's spec and its compiled arrays alike."""
    return (
        trntype == mujoco.mjtTrn.mjTRN_JOINT
        and gaintype == mujoco.mjtGain.mjGAIN_FIXED
        and biastype == mujoco.mjtBias.mjBIAS_AFFINE
        and biasprm[0] == 0
        and biasprm[1] == -gainprm[0]
        and biasprm[2] <= 0
    )


def _is_position_servo(a) -> bool:
    """A joint actuator of the spec that is a position servo with a positive ``kp``."""
    return (
        _servo_form(a.trntype, a.gaintype, a.biastype, a.gainprm, a.biasprm)
        and a.gainprm[0] > 0
        and a.gear[0] == 1
        and a.dyntype == mujoco.mjtDyn.mjDYN_NONE
    )


def _conform(spec: mujoco.MjSpec, path) -> list[str]:
    """Change what MJX or nacjax cannot run into the nearest setting that it can; return
    one line per change (nothing changes where nothing needs to)."""
    notes = []
    if spec.option.integrator == mujoco.mjtIntegrator.mjINT_IMPLICIT:
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        notes.append(
            "integrator 'implicit' is not in MJX; using 'implicitfast' (the same implicit "
            "damping, without the velocity derivatives of the Coriolis forces)"
        )
    servos = [a for a in spec.actuators if _is_position_servo(a)]
    if not servos:
        return notes  # check_flexible_joint_model says what is missing
    # an actuator on a tendon, site or body (a gripper's) goes; one on a joint that is
    # not a position servo stays, for check_flexible_joint_model to refuse by name
    others = [a for a in spec.actuators if a.trntype != mujoco.mjtTrn.mjTRN_JOINT]
    driven = {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    for a in others:
        what = a.name or f"on {a.target}"
        kind = str(a.trntype).split("_")[-1].lower()
        notes.append(f"actuator {what!r} drives a {kind}, not a joint; left out")
        spec.delete(a)
    hinge_or_slide = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    # a free or ball joint stays: check_flexible_joint_model refuses it
    held = [j for j in spec.joints if j.name not in driven and j.type in hinge_or_slide]
    if not held:
        return notes
    # what refers to a held joint goes with it: tendons over it, equalities, keyframes
    # and sensors (none of which nacjax reads)
    m = spec.compile()
    ids = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.name) for j in held}
    over = [
        t
        for t in range(m.ntendon)
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
        if m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT and m.wrap_objid[w] in ids
    ]
    for t in sorted(set(over), reverse=True):
        spec.delete(spec.tendons[t])
    for group in (spec.equalities, spec.keys, spec.sensors):
        for x in list(group):
            spec.delete(x)
    for j in held:
        notes.append(f"joint {j.name!r} has no position servo; held at its pose in the file")
        spec.delete(j)
    return notes


def _fuse_static(spec: mujoco.MjSpec, keep: str | None) -> mujoco.MjModel:
    body = spec.body(keep) if keep else None
    if body is None or body.first_joint() is not None:
        spec.compiler.fusestatic = True
        return spec.compile()
    # a joint (and, while it is there, a mass) keeps the body out of the fusion; the
    # fusion happens in the spec, so the body comes back without them
    inertial = (body.mass, np.array(body.inertia), np.array(body.ipos), body.explicitinertial)
    joint = body.add_joint(name="nacjax_keep", type=mujoco.mjtJoint.mjJNT_SLIDE)
    body.mass, body.inertia, body.explicitinertial = 1.0, [1.0, 1.0, 1.0], True
    spec.compiler.fusestatic = True
    spec.compile()
    spec.delete(joint)
    body = spec.body(keep)
    body.mass, body.inertia, body.ipos, body.explicitinertial = inertial
    spec.compiler.fusestatic = False
    return spec.compile()


def check_flexible_joint_model(m: mujoco.MjModel, path: str | Path = "<model>") -> list[int]:
    """Check that every joint is driven by one spring; return joint ids in actuator order."""
    if m.nu == 0:
        raise ModelError(
            f"{path}: no actuators; each joint needs a <position> actuator (the spring)"
        )
    joints = []
    for i in range(m.nu):
        name = m.actuator(i).name or f"actuator {i}"
        if not _servo_form(
            m.actuator_trntype[i],
            m.actuator_gaintype[i],
            m.actuator_biastype[i],
            m.actuator_gainprm[i],
            m.actuator_biasprm[i],
        ):
            raise ModelError(
                f"{path}: {name} is not a <position> actuator on a joint (kp (u - q) - kv "
                "qdot: gainprm = kp, biasprm = 0 -kp -kv)"
            )
        if m.actuator_gainprm[i, 0] <= 0:
            raise ModelError(
                f"{path}: {name} has kp = {m.actuator_gainprm[i, 0]}; the spring must be > 0"
            )
        joints.append(int(m.actuator_trnid[i, 0]))
    if len(set(joints)) != len(joints):
        raise ModelError(f"{path}: a joint is driven by more than one actuator")
    kinds = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    for j in range(m.njnt):
        if int(m.jnt_type[j]) not in kinds:
            raise ModelError(f"{path}: joint {m.joint(j).name!r} is not a hinge or slide")
        if j not in joints:
            raise ModelError(f"{path}: joint {m.joint(j).name!r} has no <position> actuator")
    if joints != sorted(joints):
        raise ModelError(f"{path}: actuators must be listed in joint order")
    return joints


def _velocity_limit(m: mujoco.MjModel) -> np.ndarray:
    for i in range(m.nnumeric):
        if m.numeric(i).name == "velocity_limit":
            data = np.asarray(m.numeric(i).data, dtype=np.float32)
            if data.shape == (m.nu,) and np.all(data > 0):
                return data
            raise ModelError(
                f"custom numeric velocity_limit must hold {m.nu} positive values, got {data}"
            )
    return np.full((m.nu,), np.inf, dtype=np.float32)


def _torque_range(m: mujoco.MjModel) -> np.ndarray:
    lo_hi = np.where(
        m.actuator_forcelimited[:, None].astype(bool), m.actuator_forcerange, [-np.inf, np.inf]
    )
    bad = np.flatnonzero(~(lo_hi[:, 0] < 0) | ~(lo_hi[:, 1] > 0))
    if bad.size:
        raise ModelError(
            f"actuator {m.actuator(int(bad[0])).name or int(bad[0])}: forcerange "
            f"{m.actuator_forcerange[bad[0]]} must hold 0 (lower < 0 < upper)"
        )
    return lo_hi


def load_plant(
    path: str | Path,
    control_dt: float = 0.01,
    payload_body: str = "payload",
    payload_radius: float = 0.03,
) -> Plant:
    """Build a :class:`Plant` from an MJCF file.

    Args:
      path: MJCF whose joints are each driven by a ``position`` actuator (the spring).
      control_dt: control period in s; a whole multiple of the model's timestep.
      payload_body: name of a body at the end effector whose mass the plant varies
        (its mass in the file should be 0); absent means no payload variations.
      payload_radius: radius of the solid sphere that gives the payload's inertia, m.

    Returns:
      The plant, with ``control_dt / timestep`` physics substeps per control tick.
    """
    m = load_mjmodel(path, keep=payload_body)
    check_flexible_joint_model(m, path)
    if not (math.isfinite(control_dt) and control_dt > 0):
        raise ModelError(f"control_dt must be > 0, got {control_dt}")
    ratio = control_dt / m.opt.timestep
    n_substeps = round(ratio)
    if n_substeps < 1 or abs(ratio - n_substeps) > 1e-6:
        raise ModelError(
            f"control_dt {control_dt} s is not a whole multiple of the timestep {m.opt.timestep} s"
        )
    if payload_radius <= 0:
        raise ModelError(f"payload_radius must be > 0, got {payload_radius}")
    pid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, payload_body)
    rng = np.where(m.jnt_limited[:, None].astype(bool), m.jnt_range, [-np.inf, np.inf])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # on this process's first device (under jax.distributed, not process 0's)
        mx = mjx.put_model(m, device=jax.local_devices()[0])
    return Plant(
        model=mx,
        stiffness=jnp.asarray(m.actuator_gainprm[:, 0], dtype=jnp.float32),
        servo_damping=jnp.asarray(-m.actuator_biasprm[:, 2], dtype=jnp.float32),
        torque_range=jnp.asarray(_torque_range(m), dtype=jnp.float32),
        joint_range=jnp.asarray(rng, dtype=jnp.float32),
        velocity_limit=jnp.asarray(_velocity_limit(m)),
        payload_radius=jnp.float32(payload_radius),
        drive=None,
        n_substeps=int(n_substeps),
        timestep=float(m.opt.timestep),
        payload_body=int(pid),
        joint_names=tuple(m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu)),
        path=str(path),
        payload_name=payload_body,
    )


# Baxter's command paths: ``'ideal'`` (eq. 1) and the drives calibrated on the paper's
# PD baseline (scripts/calibrate_baxter.py): ``'rethink'`` the chosen fit, the others the
# alternatives that fit the same column, for the spread of what the plant predicts
BAXTER_DRIVES = {
    "rethink": "baxter_drive.json",
    "rethink-viscous": "baxter_drive_servo-viscous.json",
    "rethink-latency": "baxter_drive_servo-latency.json",
}


def baxter(control_dt: float = 0.01, drive: str = "ideal") -> Plant:
    """Baxter's left arm (7 series-elastic joints), ``assets/baxter_left_arm.xml``.

    ``drive``: ``'ideal'`` (the paper's eq. 1, the command on the spring at once) or
    one of :data:`BAXTER_DRIVES`: the command path of the real arm, calibrated on the
    paper's PD baseline (``'rethink'``: a per-joint motor servo with damping across the
    spring, ``assets/baxter_drive.json``; ``'rethink-viscous'`` and ``'rethink-latency'``:
    the same with the RPI model's joint viscous friction or one tick of command
    latency, fitted alike).
    """
    plant = load_plant(asset_path("baxter_left_arm.xml"), control_dt)
    if drive == "ideal":
        return plant
    if drive in BAXTER_DRIVES:
        return plant.replace(drive=drive_from_json(asset_path(BAXTER_DRIVES[drive]), 7))
    raise ModelError(
        f"Baxter drive must be 'ideal' or one of {sorted(BAXTER_DRIVES)}, got {drive!r}"
    )


def pendulum(control_dt: float = 0.01) -> Plant:
    """The single flexible-joint pendulum, ``assets/pendulum.xml``."""
    return load_plant(asset_path("pendulum.xml"), control_dt)
