"""Training data: ``(θ_m, θ, θ̇, θ̈)`` per trajectory, saved as ``.npz`` with its config.

Arrays are ``(n_traj, T, n)``. ``θ̈`` is derived from ``θ̇`` (cubic spline by
default). Files are written atomically (a temporary file renamed into place) and
loaded without pickle.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, plants
from nacjax.learning.acceleration import acceleration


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
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        os.close(fd)
        try:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    theta_m=self.theta_m,
                    q=self.q,
                    qd=self.qd,
                    qdd=self.qdd,
                    dt=np.float64(self.dt),
                    config=np.frombuffer(json.dumps(self.config).encode(), dtype=np.uint8),
                )
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return path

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
        except (OSError, KeyError, ValueError) as err:
            raise DatasetError(f"cannot read data set {path}: {err}") from None
        ds.validate()
        return ds


def collect(
    plant: plants.Plant,
    commands,
    variation: plants.Variation | None = None,
    acceleration_method: str = "spline",
    config: dict | None = None,
) -> Dataset:
    """Command ``commands`` ``(n_traj, T, n)`` to the plant, all trajectories in one
    compiled call; record ``θ_m``, ``θ``, ``θ̇`` at each tick (the state when the
    command is sent) and derive ``θ̈``. Each trajectory starts at rest at its
    first command."""
    commands = np.asarray(commands, dtype=np.float32)
    if commands.ndim != 3 or commands.shape[-1] != plant.n_joints:
        raise DatasetError(f"commands must be (n_traj, T, {plant.n_joints}), got {commands.shape}")
    variation = plants.nominal(plant) if variation is None else variation

    def one(u):
        state = plants.reset(plant, u[0])

        def tick(s, uk):
            return plants.step(plant, variation, s, uk), (s.data.qpos, s.data.qvel)

        _, (q, qd) = jax.lax.scan(tick, state, u)
        return q, qd

    q, qd = _xla.jit(jax.vmap(one))(jnp.asarray(commands))
    q, qd = np.asarray(q), np.asarray(qd)
    qdd = acceleration(qd, plant.control_dt, acceleration_method).astype(np.float32)
    cfg = {
        "plant": plant.path,
        "joints": list(plant.joint_names),
        "dt": plant.control_dt,
        "acceleration": acceleration_method,
        **(config or {}),
    }
    ds = Dataset(theta_m=commands, q=q, qd=qd, qdd=qdd, dt=plant.control_dt, config=cfg)
    ds.validate()
    return ds
