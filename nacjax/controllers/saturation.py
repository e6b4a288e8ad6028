"""Command saturation: joint-position limits and a rate limit from the velocity limits."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from flax import struct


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
