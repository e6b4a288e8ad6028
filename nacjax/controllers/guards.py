"""Wrappers that guard a controller: saturation and the fault guard.

:func:`saturated` clips the command to the joint-position limits and to a rate
limit from the velocity limits. :func:`fault_guard` keeps faults from the plant: a
non-finite measurement or reference, or a non-finite command (e.g. from non-finite
weights), makes the step hold the last good command (clipped to the position
limits) and leave ``â`` and the law's state as they were; a non-finite ``â`` update
is likewise not applied. Each is a bit of ``StepInfo.fault`` (:data:`FAULT_BITS`);
the next step with good inputs computes a command again (rate-limited from the
held one, where saturated). Both wrap any :class:`Controller`::

    ctrl = fault_guard(saturated(neural_adaptive(net, dt=0.01), limits_from_plant(plant)))
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from flax import struct

from nacjax._tree import tree_where
from nacjax.controllers.base import Controller

# StepInfo.fault bits
FAULT_MEASUREMENT, FAULT_REFERENCE, FAULT_COMMAND, FAULT_ADAPTATION = 1, 2, 4, 8
FAULT_BITS = {
    "measurement": FAULT_MEASUREMENT,
    "reference": FAULT_REFERENCE,
    "command": FAULT_COMMAND,
    "adaptation": FAULT_ADAPTATION,
}


@struct.dataclass
class CommandLimits:
    """Limits on the motor-position command, each ``(n,)``.

    Attributes:
      lower, upper: position limits, rad (``±inf``: none).
      max_step: largest change per control tick, rad (``velocity_limit * dt``; ``inf``: none).
    """

    lower: jnp.ndarray
    upper: jnp.ndarray
    max_step: jnp.ndarray


def no_limits(n: int) -> CommandLimits:
    inf = jnp.full((n,), jnp.inf)
    return CommandLimits(lower=-inf, upper=inf, max_step=inf)


def limits_from_plant(plant, margin: float = 0.0, rate: bool = True) -> CommandLimits:
    """The plant's joint limits (shrunk by ``margin`` rad) and, if ``rate``, a per-tick
    step limit of ``velocity_limit * control_dt``."""
    rng = np.asarray(plant.joint_range, dtype=np.float32)
    lower, upper = rng[:, 0] + margin, rng[:, 1] - margin
    if np.any(lower > upper):
        raise ValueError(f"margin {margin} rad leaves an empty joint range")
    step = (
        np.asarray(plant.velocity_limit, dtype=np.float32) * plant.control_dt
        if rate
        else np.full(plant.n_joints, np.inf, np.float32)
    )
    return CommandLimits(
        lower=jnp.asarray(lower), upper=jnp.asarray(upper), max_step=jnp.asarray(step)
    )


def saturate(limits: CommandLimits, command: jnp.ndarray, previous: jnp.ndarray):
    """Clip ``command`` to the position limits and to ``previous ± max_step``.

    Returns:
      ``(clipped, active)``: ``active`` is ``(n,)`` bool, true where a limit bit.
    """
    lo = jnp.maximum(limits.lower, previous - limits.max_step)
    hi = jnp.minimum(limits.upper, previous + limits.max_step)
    clipped = jnp.clip(command, lo, hi)
    return clipped, clipped != command


def saturated(controller: Controller, limits: CommandLimits) -> Controller:
    """``controller`` with its command clipped by :func:`saturate` to ``limits``, from
    the last command sent; ``StepInfo.saturated`` says where a limit bit."""

    def step(gains, regressor_params, state, q, qd, ref, adapt_active=True):
        cmd, new, info = controller.step(gains, regressor_params, state, q, qd, ref, adapt_active)
        theta_m, active = saturate(limits, cmd, state.last_command)
        info = info.replace(saturated=info.saturated | active)
        return theta_m, new._replace(last_command=theta_m), info

    return dataclasses.replace(
        controller, step=step, limits=limits, structure=_wrapped(controller, "saturated")
    )


def _wrapped(controller: Controller, name: str):
    s = controller.structure
    return None if s is None else s.wrapped(name)


def _all_finite(*xs):
    return jnp.all(jnp.asarray([jnp.all(jnp.isfinite(x)) for x in xs]))


def fault_guard(controller: Controller) -> Controller:
    """``controller`` that never sends a non-finite command (see the module docstring).

    Wrap it around :func:`saturated`: the held command is clipped to those limits.
    """

    def step(gains, regressor_params, state, q, qd, ref, adapt_active=True):
        theta_m, new, info = controller.step(
            gains, regressor_params, state, q, qd, ref, adapt_active
        )
        meas_ok = _all_finite(q, qd)
        ref_ok = _all_finite(ref.q, ref.qd, ref.qdd)
        cmd_ok = _all_finite(theta_m)
        a_ok = _all_finite(new.a_hat) if controller.adaptive else jnp.bool_(True)
        inputs_ok = meas_ok & ref_ok
        good = inputs_ok & cmd_ok
        keep = good & a_ok
        hold = state.last_command
        if controller.limits is not None:
            hold = jnp.clip(hold, controller.limits.lower, controller.limits.upper)
        theta_m = jnp.where(good, theta_m, hold)
        fault = (
            jnp.where(meas_ok, 0, FAULT_MEASUREMENT)
            | jnp.where(ref_ok, 0, FAULT_REFERENCE)
            | jnp.where(cmd_ok | ~inputs_ok, 0, FAULT_COMMAND)
            | jnp.where(a_ok | ~good, 0, FAULT_ADAPTATION)
        ).astype(jnp.int32)
        new = new._replace(
            a_hat=jnp.where(keep, new.a_hat, state.a_hat),
            adapt_state=tree_where(keep, new.adapt_state, state.adapt_state),
            last_command=theta_m,
        )
        info = info.replace(
            saturated=jnp.where(good, info.saturated, True),
            a_dot=jnp.where(keep, info.a_dot, 0.0),
            fault=info.fault | fault,
        )
        return theta_m, new, info

    return dataclasses.replace(controller, step=step, structure=_wrapped(controller, "fault_guard"))
