"""A supervisor: the adaptive controller hands over to PD before it runs away.

:func:`supervised` watches the wrapped controller's tracking error and its time at the
command limits. When ``|e|`` on any joint passes ``error_bound`` (rad), or the command
has been at a position or rate limit for ``limit_ticks`` ticks in a row, it trips and
stays tripped: from that tick the command is the PD baseline's (eq. 4, the rollout's
PD gains, clipped to the same limits), ``â`` is reset to its initial value and no longer
adapts, and every tick from then carries :data:`FAULT_SUPERVISOR` in
``StepInfo.fault``, so the log says when. Wrap it outside :func:`saturated` (it reads
the saturation flags) and inside :func:`fault_guard`::

    ctrl = fault_guard(supervised(saturated(neural_adaptive(net), limits), 0.5, 100))
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from nacjax.controllers.base import Controller
from nacjax.controllers.guards import saturate
from nacjax.controllers.pd_baseline import pd_command

FAULT_SUPERVISOR = 16


class SupervisorState(NamedTuple):
    """``tripped`` (1 once tripped), ``at_limit`` (ticks in a row at a limit), ``a0``
    (the estimate ``â`` is reset to); float32 all, as a real-time step keeps its state."""

    tripped: jnp.ndarray
    at_limit: jnp.ndarray
    a0: jnp.ndarray


def supervised(controller: Controller, error_bound: float, limit_ticks: int) -> Controller:
    """``controller`` under a supervisor (see the module docstring).

    Args:
      error_bound: rad, > 0: the largest ``|θ − θ_d|`` on any joint it lets pass.
      limit_ticks: >= 1: the most ticks in a row at a command limit it lets pass.
    """
    if not error_bound > 0:
        raise ValueError(f"supervisor error_bound must be > 0 rad, got {error_bound}")
    if int(limit_ticks) < 1:
        raise ValueError(f"supervisor limit_ticks must be >= 1, got {limit_ticks}")
    limits = controller.limits

    def init(a0, q0):
        inner = controller.init(a0, q0)
        zero = jnp.float32(0.0)
        sup = SupervisorState(zero, zero, jnp.asarray(a0, jnp.float32))
        return inner._replace(memory=(inner.memory, sup))

    def step(gains, regressor_params, state, q, qd, ref, adapt_active=True):
        inner_memory, sup = state.memory
        inner = state._replace(memory=inner_memory)
        cmd, new, info = controller.step(gains, regressor_params, inner, q, qd, ref, adapt_active)
        at_limit = jnp.where(jnp.any(info.saturated), sup.at_limit + 1.0, 0.0)
        away = jnp.any(jnp.abs(q - ref.q) > error_bound)
        tripped = (sup.tripped > 0) | away | (at_limit >= limit_ticks)
        fallback, _ = pd_command(gains.pd, q, qd, ref)
        if limits is not None:
            fallback, _ = saturate(limits, fallback, state.last_command)
        theta_m = jnp.where(tripped, fallback, cmd)
        new = new._replace(
            a_hat=jnp.where(tripped, sup.a0, new.a_hat),
            last_command=theta_m,
            memory=(new.memory, SupervisorState(tripped.astype(jnp.float32), at_limit, sup.a0)),
        )
        info = info.replace(
            a_dot=jnp.where(tripped, 0.0, info.a_dot),
            fault=info.fault | jnp.where(tripped, FAULT_SUPERVISOR, 0).astype(jnp.int32),
        )
        return theta_m, new, info

    s = controller.structure
    if s is not None:
        s = dataclasses.replace(
            s.wrapped("supervised"), supervisor=(float(error_bound), int(limit_ticks))
        )
    return dataclasses.replace(controller, init=init, step=step, structure=s)


def takeover(fault, t) -> float | None:
    """The time (s) of the first tick the supervisor's bit is set in a log's ``fault``
    ``(T,)`` at times ``t``; ``None``: it never took over."""
    hit = np.flatnonzero(np.asarray(fault).astype(np.int64) & FAULT_SUPERVISOR)
    return float(np.asarray(t)[hit[0]]) if hit.size else None
