"""A logged run of a robot: what ``nacjax identify`` fits a plant to.

``LOG.npz`` holds ``t`` ``(T,)`` (s, evenly spaced: the control period), ``theta_m``
``(T, n)`` (the motor-position command, held from ``t[k]`` to ``t[k+1]``), ``q``
``(T, n)`` (joint positions measured at ``t[k]``, rad) and optionally ``qd`` ``(T, n)``
(joint velocities, rad/s). :func:`load_log` checks it against the plant it is fitted
to; :func:`record_log` makes one from a simulated plant (open loop, with sensor
noise), for trying identification where the true parameters are known.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla, plants
from nacjax.storage import write_bytes_atomic


class LogError(ValueError):
    """The log cannot be fitted (bad shapes, values or period)."""


@dataclasses.dataclass(frozen=True)
class PlantLog:
    """A validated log (NumPy arrays, float64 time)."""

    t: np.ndarray
    theta_m: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None

    @property
    def dt(self) -> float:
        """The control period, s."""
        return float(np.median(np.diff(self.t)))

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]

    def save(self, path: str | Path) -> Path:
        import io

        buf = io.BytesIO()
        arrays = {"t": self.t, "theta_m": self.theta_m, "q": self.q}
        if self.qd is not None:
            arrays["qd"] = self.qd
        np.savez(buf, **arrays)
        return write_bytes_atomic(path, buf.getvalue())


def check_log(t, theta_m, q, qd=None, source: str = "log") -> PlantLog:
    """A :class:`PlantLog` from arrays, or one :class:`LogError` naming what is wrong."""
    arrays = {"t": t, "theta_m": theta_m, "q": q}
    if qd is not None:
        arrays["qd"] = qd
    out = {}
    for name, a in arrays.items():
        try:
            a = np.asarray(a, dtype=np.float64)
        except (TypeError, ValueError):
            raise LogError(f"{source}: {name} is not numeric") from None
        if not np.all(np.isfinite(a)):
            bad = int(np.size(a) - np.isfinite(a).sum())
            raise LogError(f"{source}: {name} has {bad} non-finite value(s) (NaN or inf)")
        out[name] = a
    t = out["t"]
    if t.ndim != 1 or t.size < 3:
        raise LogError(f"{source}: t must have shape (T,) with T >= 3, got {t.shape}")
    T = t.size
    for name in ("theta_m", "q", "qd"):
        a = out.get(name)
        if a is None:
            continue
        if a.ndim == 1:
            a = out[name] = a[:, None]
        if a.ndim != 2 or a.shape[0] != T:
            raise LogError(f"{source}: {name} must have shape ({T}, n) like t, got {a.shape}")
    n = out["q"].shape[1]
    for name in ("theta_m", "qd"):
        if name in out and out[name].shape[1] != n:
            raise LogError(
                f"{source}: {name} has {out[name].shape[1]} joints, q has {n}; they must agree"
            )
    step = np.diff(t)
    dt = float(np.median(step))
    if dt <= 0 or np.max(np.abs(step - dt)) > 1e-6 * max(1.0, dt) + 1e-9:
        raise LogError(
            f"{source}: t must be evenly spaced and increasing (the control period); its steps "
            f"range from {step.min():g} to {step.max():g} s"
        )
    return PlantLog(
        t=t,
        theta_m=out["theta_m"].astype(np.float32),
        q=out["q"].astype(np.float32),
        qd=None if "qd" not in out else out["qd"].astype(np.float32),
    )


def load_log(path: str | Path) -> PlantLog:
    """Read and check ``LOG.npz``."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise LogError(f"{path}: not a readable .npz file ({err})") from None
    missing = [k for k in ("t", "theta_m", "q") if k not in arrays]
    if missing:
        raise LogError(
            f"{path}: missing array(s) {missing}; a log holds t (T,), theta_m (T, n), q (T, n) "
            "and optionally qd (T, n)"
        )
    return check_log(arrays["t"], arrays["theta_m"], arrays["q"], arrays.get("qd"), str(path))


def check_against(log: PlantLog, plant: plants.Plant, source: str = "log") -> None:
    """The log's joint count is ``plant``'s (its period is checked where the plant is
    loaded at it, :func:`~nacjax.identification.command.plant_for_log`)."""
    if log.n_joints != plant.n_joints:
        raise LogError(
            f"{source} has {log.n_joints} joint(s), the model ({plant.path}) has "
            f"{plant.n_joints} ({', '.join(plant.joint_names)})"
        )


def record_log(
    plant: plants.Plant,
    variation: plants.Variation,
    theta_m,
    q0=None,
    key: jax.Array | None = None,
    with_qd: bool = True,
) -> PlantLog:
    """An open-loop log of ``plant`` under commands ``theta_m`` ``(T, n)``, measured
    with the variation's sensor noise (``noise_std_q``, ``noise_std_qd``) at the start
    of each tick, as a robot's log would be."""
    theta_m = jnp.asarray(theta_m, jnp.float32)
    q0 = theta_m[0] if q0 is None else jnp.asarray(q0, jnp.float32)
    key = jax.random.PRNGKey(0) if key is None else key

    def run(theta_m, q0, key):
        _, seen = plants.rollout(plant, variation, plants.reset(plant, q0), theta_m, "before")
        kq, kd = jax.random.split(key)
        q = seen.q + variation.noise_std_q * jax.random.normal(kq, seen.q.shape)
        qd = seen.qd + variation.noise_std_qd * jax.random.normal(kd, seen.qd.shape)
        return q, qd

    q, qd = _xla.jit(run)(theta_m, q0, key)
    t = np.arange(theta_m.shape[0]) * plant.control_dt
    return check_log(t, np.asarray(theta_m), np.asarray(q), np.asarray(qd) if with_qd else None)
