"""Plant parameters fitted to a log by gradients through the plant rollout.

The log is cut into segments of ``segment_s`` (multiple shooting): each segment is
simulated from its own initial joint state under the logged commands, so an error
never grows over the whole log and the gradients stay sane. The residuals are the
simulated minus the measured joint positions after every tick (and, where the log
has them, velocities, weighted by ``velocity_weight``), plus each segment's initial
state against the measurement at its start. The unknowns are the plant parameters
(:mod:`~nacjax.identification.params`, normalised by their starting values) and each
segment's initial state; the fit is Levenberg–Marquardt on the Jacobian from
forward-mode autodiff (``jax.jacfwd`` per segment, a few columns), with the
segments' initial states eliminated per segment (a Schur complement), and the
parameters kept inside their bounds (``>= 0``).

Pure functions for a script of one's own: :func:`problem` (what is fitted),
:func:`residuals` and :func:`loss` (one segment, all segments), :func:`jacobian`
(the residuals' derivatives, hence the loss's gradient) and :func:`lm_step` (one
iteration);
:func:`nacjax.identification.command.identify` runs the whole fit and writes its files.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax import plants
from nacjax._mjx import mjx
from nacjax.identification import params as P
from nacjax.identification.log import LogError, PlantLog
from nacjax.plants.drive import drive_init


@dataclasses.dataclass(frozen=True)
class IdentifyConfig:
    """How to fit.

    Attributes:
      iterations: Levenberg–Marquardt steps.
      segment_s: simulated segment length, s.
      velocity_weight: rad of position residual per rad/s of velocity residual (where
        the log has ``qd``).
      free_initial_state: fit each segment's initial state too (else it is the
        measured one, with velocities from central differences of ``q`` where the log
        has none).
    """

    iterations: int = 30
    segment_s: float = 0.2
    velocity_weight: float = 0.1
    free_initial_state: bool = True

    def __post_init__(self):
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if not (self.segment_s > 0 and math.isfinite(self.segment_s)):
            raise ValueError(f"segment_s must be > 0, got {self.segment_s}")
        if not self.velocity_weight >= 0:
            raise ValueError(f"velocity_weight must be >= 0, got {self.velocity_weight}")


@struct.dataclass
class Segments:
    """``S`` segments of ``L`` ticks: commands ``theta`` and measurements ``q``, ``qd``
    after each tick ``(S, L, n)``; the measured state at the start ``q0``, ``qd0`` and the
    command before it ``prev`` ``(S, n)``; ``start`` the first tick of each ``(S,)``."""

    theta: jnp.ndarray
    q: jnp.ndarray
    qd: jnp.ndarray
    q0: jnp.ndarray
    qd0: jnp.ndarray
    prev: jnp.ndarray
    start: jnp.ndarray


def segments(log: PlantLog, length: int) -> Segments:
    """The log cut into whole segments of ``length`` ticks (the rest is left out)."""
    T = log.t.size
    if length < 1 or T < length + 1:
        raise LogError(f"the log has {T} samples; a segment needs {length + 1} (shorten segment_s)")
    starts = np.arange(0, T - length, length)
    qd = log.qd if log.qd is not None else np.gradient(log.q, log.dt, axis=0)
    idx = starts[:, None] + np.arange(1, length + 1)
    return Segments(
        theta=jnp.asarray(log.theta_m[starts[:, None] + np.arange(length)]),
        q=jnp.asarray(log.q[idx]),
        qd=jnp.asarray(qd[idx]),
        q0=jnp.asarray(log.q[starts]),
        qd0=jnp.asarray(qd[starts]),
        prev=jnp.asarray(log.theta_m[np.maximum(starts - 1, 0)]),
        start=jnp.asarray(starts),
    )


@dataclasses.dataclass(frozen=True)
class Problem:
    """What is fitted: ``names`` of ``plant`` (with ``variation``), each as a block of
    the vector ``u = value / scale`` (``scale``: the starting value, or the parameter's
    typical size where that is 0), ``u`` bounded below by ``lower``."""

    plant: plants.Plant
    variation: plants.Variation
    names: tuple[str, ...]
    sizes: tuple[int, ...]
    scale: np.ndarray
    lower: np.ndarray
    u0: np.ndarray
    velocity_weight: float
    has_qd: bool
    free_initial_state: bool

    def values(self, u) -> dict:
        out, i = {}, 0
        for name, k in zip(self.names, self.sizes, strict=True):
            x = u[i : i + k] * self.scale[i : i + k]
            out[name] = x if P.PARAMS[name].per_joint else x[0]
            i += k
        return out


def problem(
    plant: plants.Plant,
    names,
    variation: plants.Variation | None = None,
    velocity_weight: float = 0.1,
    has_qd: bool = True,
    free_initial_state: bool = True,
) -> Problem:
    """The fit of ``names`` (:data:`~nacjax.identification.params.PARAMS`) on ``plant``,
    starting from the values in ``plant`` and ``variation`` (default: nominal)."""
    names = P.check_names(names, plant)
    variation = plants.nominal(plant) if variation is None else variation
    start = P.read(plant, variation, names)
    sizes, scale, lower = [], [], []
    for name in names:
        x = np.atleast_1d(np.asarray(start[name], np.float64))
        if name == "rate_limit" and not np.all(np.isfinite(x)):
            raise ValueError("rate_limit is unlimited (inf) in the model: no gradient to follow")
        typical = P.PARAMS[name].scale
        s = np.where(np.abs(x) > 0, np.abs(x), typical)
        sizes.append(x.size)
        scale.append(s)
        # the spring stays positive; everything else >= 0
        lower.append(np.full(x.size, 1e-3 if name == "stiffness" else 0.0))
    scale = np.concatenate(scale).astype(np.float32)
    u0 = np.concatenate([np.atleast_1d(np.asarray(start[n], np.float32)) for n in names]) / scale
    return Problem(
        plant=plant,
        variation=variation,
        names=names,
        sizes=tuple(sizes),
        scale=scale,
        lower=np.concatenate(lower).astype(np.float32),
        u0=u0.astype(np.float32),
        velocity_weight=float(velocity_weight),
        has_qd=bool(has_qd),
        free_initial_state=bool(free_initial_state),
    )


# a segment's initial state is fitted as a correction normalised by these (rad, rad/s)
_Q_SCALE, _QD_SCALE = 1e-2, 1e-1


def simulate(pr: Problem, u, dx, seg) -> plants.Measurement:
    """One segment simulated with parameters ``u`` and initial-state correction ``dx``
    ``(2n,)``: the joint state after each of its ticks, ``(L, n)`` each."""
    n = pr.plant.n_joints
    plant, variation = P.apply(pr.plant, pr.variation, pr.values(u))
    q0 = seg.q0 + _Q_SCALE * dx[:n]
    qd0 = seg.qd0 + _QD_SCALE * dx[n:]
    if variation.drive is None:
        # each step computes what it needs from (qpos, qvel, ctrl): no forward pass at reset
        data = mjx.make_data(plant.model).replace(qpos=q0, qvel=qd0, ctrl=q0)
        state = plants.PlantState(data=data, tick=jnp.int32(0), drive=drive_init(q0))
    else:
        # the drive needs the bias force at the start: the servo settled on the previous
        # command, motor = command + gravity feedforward
        state = plants.reset(plant, q0, qd0)
        kp = plant.stiffness * variation.stiffness_scale
        motor = seg.prev + variation.drive.gravity_ff * state.data.qfrc_bias[:n] / kp
        state = state.replace(
            drive=plants.DriveState(
                setpoint=seg.prev, integral=jnp.zeros(n), motor=motor, command=seg.prev
            )
        )
    return plants.rollout(plant, variation, state, seg.theta)[1]


def _residuals(pr: Problem, sim: plants.Measurement, dx, seg) -> jnp.ndarray:
    n = pr.plant.n_joints
    w = pr.velocity_weight
    parts = [(sim.q - seg.q).ravel(), _Q_SCALE * dx[:n]]
    if pr.has_qd:
        parts += [w * (sim.qd - seg.qd).ravel(), w * _QD_SCALE * dx[n:]]
    return jnp.concatenate(parts)


def residuals(pr: Problem, u, dx, seg) -> jnp.ndarray:
    """One segment's residual vector (rad): positions after each tick, velocities
    (weighted) where the log has them, and the initial state against its measurement."""
    return _residuals(pr, simulate(pr, u, dx, seg), dx, seg)


def evaluate(pr: Problem, u, dx, segs: Segments) -> tuple[jnp.ndarray, plants.Measurement]:
    """``(loss, simulated)``: the loss (half the sum of squared residuals per segment,
    averaged over segments) and every segment's simulated joint state ``(S, L, n)``."""
    sim = jax.vmap(lambda d, s: simulate(pr, u, d, s))(dx, segs)
    r = jax.vmap(lambda m, d, s: _residuals(pr, m, d, s))(sim, dx, segs)
    return 0.5 * jnp.mean(jnp.sum(jnp.square(r), axis=-1)), sim


def loss(pr: Problem, u, dx, segs: Segments) -> jnp.ndarray:
    """The loss of :func:`evaluate` alone."""
    return evaluate(pr, u, dx, segs)[0]


def jacobian(pr: Problem, u, dx, seg) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """``(r, dr/du, dr/ddx)`` of one segment, by forward mode (``jax.jacfwd``: one
    tangent per parameter and initial-state number, through MuJoCo's solver as it is).
    The loss's gradient in ``u`` is ``sum over segments of (dr/du)ᵀ r``, averaged."""
    f = lambda u_, dx_: residuals(pr, u_, dx_, seg)  # noqa: E731
    A, B = jax.jacfwd(f, argnums=(0, 1))(u, dx)
    return f(u, dx), A, B


class LMState(NamedTuple):
    """``u`` the parameters (normalised), ``dx`` ``(S, 2n)`` the initial-state
    corrections, ``mu`` the damping, ``cost`` the loss at ``(u, dx)``, ``accepted``."""

    u: jnp.ndarray
    dx: jnp.ndarray
    mu: jnp.ndarray
    cost: jnp.ndarray
    accepted: jnp.ndarray


def lm_init(pr: Problem, segs: Segments, cost=None) -> LMState:
    """The starting values, no initial-state correction; ``cost``: the loss there if
    already known (else computed)."""
    S, n = segs.q0.shape
    u, dx = jnp.asarray(pr.u0), jnp.zeros((S, 2 * n))
    cost = loss(pr, u, dx, segs) if cost is None else cost
    return LMState(u, dx, jnp.float32(1e-2), cost, jnp.bool_(True))


def lm_step(pr: Problem, segs: Segments, st: LMState) -> LMState:
    """One Levenberg–Marquardt iteration (accepted when it lowers the loss; else the
    damping grows and the state stays)."""

    r, A, B = jax.vmap(lambda dx, seg: jacobian(pr, st.u, dx, seg))(st.dx, segs)
    if not pr.free_initial_state:
        B = jnp.zeros_like(B)
    Huu = jnp.einsum("smp,smq->pq", A, A)
    Hux = jnp.einsum("smp,smk->spk", A, B)
    Hxx = jnp.einsum("smk,sml->skl", B, B)
    gu = jnp.einsum("smp,sm->p", A, r)
    gx = jnp.einsum("smk,sm->sk", B, r)
    k = Hxx.shape[-1]
    eye = jnp.eye(k)
    Dxx = Hxx + st.mu * jnp.diagonal(Hxx, axis1=1, axis2=2)[..., None] * eye + 1e-9 * eye
    Xh = jnp.linalg.solve(Dxx, jnp.swapaxes(Hux, 1, 2))  # (S, k, p)
    Xg = jnp.linalg.solve(Dxx, gx[..., None])[..., 0]  # (S, k)
    p = Huu.shape[0]
    Suu = (
        Huu
        + st.mu * jnp.diag(jnp.diag(Huu))
        + 1e-9 * jnp.eye(p)
        - jnp.einsum("spk,skq->pq", Hux, Xh)
    )
    b = gu - jnp.einsum("spk,sk->p", Hux, Xg)
    du = -jnp.linalg.solve(Suu, b)
    ddx = -(Xg + jnp.einsum("skp,p->sk", Xh, du))
    u_new = jnp.maximum(st.u + du, jnp.asarray(pr.lower))
    dx_new = st.dx + ddx if pr.free_initial_state else st.dx
    cost = loss(pr, u_new, dx_new, segs)
    ok = jnp.isfinite(cost) & (cost < st.cost)
    return LMState(
        u=jnp.where(ok, u_new, st.u),
        dx=jnp.where(ok, dx_new, st.dx),
        mu=jnp.clip(jnp.where(ok, st.mu / 3.0, st.mu * 4.0), 1e-7, 1e7),
        cost=jnp.where(ok, cost, st.cost),
        accepted=ok,
    )
