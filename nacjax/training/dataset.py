"""Training data: ``(θ_m, θ, θ̇, θ̈)`` per trajectory, saved as ``.npz`` with its config.

Arrays are ``(n_traj, T, n)``. ``θ̈`` is derived from ``θ̇`` (cubic spline by
default). Files are written atomically (a temporary file renamed into place) and
loaded without pickle.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from nacjax import _xla, plants
from nacjax.acceleration import acceleration
from nacjax.storage import fingerprint, load_npz, save_npz


class DatasetError(ValueError):
    """A data set that cannot be used for training."""


@dataclasses.dataclass
class Dataset:
    """Recorded trajectories.

    Attributes:
      theta_m, q, qd, qdd: ``(n_traj, T, n)`` float32: command, joint position,
        velocity, acceleration at each control tick.
      dt: sample period, s.
      config: how the data were made (plant, excitation, seed, …); JSON-able.
    """

    theta_m: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    dt: float
    config: dict

    @property
    def n_joints(self) -> int:
        return self.q.shape[-1]

    def validate(self, joint_range=None) -> None:
        """Reject empty, mis-shaped, non-finite data, or data outside ``joint_range``."""
        arrays = {"theta_m": self.theta_m, "q": self.q, "qd": self.qd, "qdd": self.qdd}
        shape = self.q.shape
        if len(shape) != 3 or 0 in shape:
            raise DatasetError(
                f"data set arrays must be (n_traj, T, n) and non-empty, got q {shape}"
            )
        for name, a in arrays.items():
            if a.shape != shape:
                raise DatasetError(f"data set {name} has shape {a.shape}, q has {shape}")
            bad = ~np.isfinite(a)
            if bad.any():
                traj = sorted(set(np.argwhere(bad)[:, 0].tolist()))[:5]
                raise DatasetError(f"data set {name} holds NaN or Inf (trajectories {traj})")
        if not (self.dt > 0):
            raise DatasetError(f"data set dt must be > 0, got {self.dt}")
        if joint_range is not None:
            jr = np.asarray(joint_range)
            tol = 0.05  # rad: the springs let the link overshoot a command at the limit a little
            for name in ("theta_m", "q"):
                a = arrays[name]
                lo, hi = a.min(axis=(0, 1)), a.max(axis=(0, 1))
                out = np.where((lo < jr[:, 0] - tol) | (hi > jr[:, 1] + tol))[0]
                if out.size:
                    j = int(out[0])
                    raise DatasetError(
                        f"data set {name} leaves the joint limits on joint {j}: "
                        f"[{lo[j]:.3f}, {hi[j]:.3f}] outside [{jr[j, 0]:.3f}, {jr[j, 1]:.3f}]"
                    )

    def save(self, path: str | Path) -> Path:
        return save_npz(
            path,
            theta_m=self.theta_m,
            q=self.q,
            qd=self.qd,
            qdd=self.qdd,
            dt=np.float64(self.dt),
            config=np.frombuffer(json.dumps(self.config).encode(), dtype=np.uint8),
        )

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        path = Path(path)
        if not path.is_file():
            raise DatasetError(f"data set not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                ds = cls(
                    theta_m=z["theta_m"],
                    q=z["q"],
                    qd=z["qd"],
                    qdd=z["qdd"],
                    dt=float(z["dt"]),
                    config=json.loads(bytes(z["config"]).decode()),
                )
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as err:
            raise DatasetError(f"cannot read data set {path}: {err}") from None
        ds.validate()
        return ds


def _collect_one(plant: plants.Plant, variation: plants.Variation, u):
    _, meas = plants.rollout(plant, variation, plants.reset(plant, u[0]), u, record="before")
    return meas.q, meas.qd


# one compiled program per plant structure and batch shape, shared by every call (the
# plant and the variation are arguments, not constants of the program)
_collect_batch = _xla.jit(jax.vmap(_collect_one, in_axes=(None, None, 0)))


def collect(
    plant: plants.Plant,
    commands,
    variation: plants.Variation | None = None,
    acceleration_method: str = "spline",
    config: dict | None = None,
    parts_dir: str | Path | None = None,
    chunk: int = 8,
    progress: bool = False,
) -> Dataset:
    """Command ``commands`` ``(n_traj, T, n)`` to the plant and record ``θ_m``, ``θ``,
    ``θ̇`` at each tick (the state when the command is sent); derive ``θ̈``. Each
    trajectory starts at rest at its first command.

    Without ``parts_dir`` all trajectories run in one compiled call. With it, they
    run ``chunk`` at a time and each chunk is saved to ``parts_dir`` as it finishes;
    a chunk already there (made from the same commands and plant) is loaded instead
    of run again, so an interrupted collection continues where it stopped. Damaged
    part files are run again. Remove ``parts_dir`` once the data set is saved.
    """
    commands = np.asarray(commands, dtype=np.float32)
    if commands.ndim != 3 or commands.shape[-1] != plant.n_joints:
        raise DatasetError(f"commands must be (n_traj, T, {plant.n_joints}), got {commands.shape}")
    if not (isinstance(chunk, int) and chunk >= 1):
        raise DatasetError(f"chunk must be an integer >= 1, got {chunk!r}")
    variation = plants.nominal(plant) if variation is None else variation
    run = functools.partial(_collect_batch, plant, variation)
    if parts_dir is None:
        q, qd = run(jnp.asarray(commands))
        q, qd = np.asarray(q), np.asarray(qd)
    else:
        q, qd = _collect_in_parts(plant, run, commands, variation, Path(parts_dir), chunk, progress)
    qdd = acceleration(qd, plant.control_dt, acceleration_method).astype(np.float32)
    cfg = {
        "plant": plant.path,
        "drive": plants.drive_as_dict(variation.drive),
        "joints": list(plant.joint_names),
        "dt": plant.control_dt,
        "acceleration": acceleration_method,
        **(config or {}),
    }
    ds = Dataset(theta_m=commands, q=q, qd=qd, qdd=qdd, dt=plant.control_dt, config=cfg)
    ds.validate()
    return ds


def _collect_in_parts(plant, run, commands, variation, parts_dir: Path, chunk: int, progress):
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(variation)]
    starts = range(0, commands.shape[0], chunk)
    qs, qds, reused = [], [], 0
    for i in tqdm(starts, desc="collect", unit="part", disable=not progress):
        u = commands[i : i + chunk]
        tag = fingerprint(plant.path, plant.control_dt, u, *leaves)
        path = parts_dir / f"part-{i // chunk:04d}.npz"
        saved = load_npz(path)
        if saved is not None and saved[1].get("fingerprint") == tag:
            q, qd = saved[0]["q"], saved[0]["qd"]
            reused += 1
        else:
            if path.exists():
                why = "cannot be read" if saved is None else "is of another collection"
                print(f"collect: {path} {why}; collecting that part again", file=sys.stderr)
            q, qd = (np.asarray(x) for x in run(jnp.asarray(u)))
            save_npz(path, {"fingerprint": tag}, q=q, qd=qd)
        qs.append(q)
        qds.append(qd)
    if reused:
        print(f"collect: {reused} of {len(starts)} chunks were already saved", file=sys.stderr)
    return np.concatenate(qs), np.concatenate(qds)


def self_contacts(path, q, stride: int = 10, mask=None) -> dict:
    """How many of the recorded states ``q`` ``(n_traj, T, n)`` (every ``stride``-th)
    have the arm touching itself (:func:`self_contact_mask`): states the real arm
    cannot reach as recorded. ``mask``: that function's result for ``q`` where it was
    already computed (read, not computed again)."""
    states = np.asarray(q).reshape(-1, np.shape(q)[-1])[::stride]
    if mask is None:
        mask = self_contact_mask(path, states[None])
    else:
        mask = np.asarray(mask).reshape(-1)[::stride]
    touching = int(mask.sum())
    return {
        "checked": int(len(states)),
        "touching": touching,
        "fraction": touching / max(1, len(states)),
    }


def self_contact_mask(path, q) -> np.ndarray:
    """``(n_traj, T)``: whether the arm touches itself in each state of ``q``
    ``(n_traj, T, n)``: a contact between two bodies other than the world, by MuJoCo
    C's collision detection on the collision geoms of the model of ``path`` (a plant's
    file; its geoms' contype and conaffinity, even where its option turns contacts off)."""
    import mujoco

    from nacjax.plants import actuated_qpos, load_mjmodel

    m = load_mjmodel(path)
    # the file's collision geoms (contype/conaffinity), even where its option turns
    # contacts off for the simulation
    m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    adr = actuated_qpos(m)
    q = np.asarray(q)
    states = q.reshape(-1, q.shape[-1])
    touching = np.zeros(len(states), bool)
    for k, x in enumerate(states):
        d.qpos[adr] = x
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon:
            bodies = m.geom_bodyid[d.contact.geom[: d.ncon]]
            touching[k] = bool(np.any((bodies[:, 0] > 0) & (bodies[:, 1] > 0)))
    return touching.reshape(q.shape[:-1])
