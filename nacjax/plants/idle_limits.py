"""A control tick of MJX steps without the joint-limit rows where no rollout of the
batch needs them.

MJX builds a constraint row for every limited slide or hinge joint in every step,
active or not (an inactive row has a zero Jacobian), so the constraint solver runs
each step even when no joint is at its limit: on Baxter it is about 70 % of the
plant's step on an H200 (``benchmarks/plant_variants.py``). A row is active only where
``min(q − lo, hi − q) < margin`` at the step's start (MJX's ``_efc_limit_slide_hinge``);
where no row is, the step with limits disabled is the same step, up to the solver's
rounding.

Inside :func:`vmap_rollouts` (on an accelerator, or where asked), :func:`tick` steps a
control tick's substeps with ``DisableBit.LIMIT`` (no rows, no solver), noting whether
any substep started with an active row, and asks the whole batch (one ``psum`` over the rollout axis) whether any
rollout did; only then is the tick stepped again with the rows. The batch's decision
is one ``lax.cond`` a tick, so the full step is not computed where no rollout needs
it (a decision per substep costs more than it saves on the CPU: the conditional's
operands are the whole MJX data). Outside it (one rollout, or a ``jax.vmap`` of one's
own) every substep is ``mjx.step`` itself: a per-rollout decision under ``vmap`` would
compute both branches. Models with ball-joint or tendon limits
(``DisableBit.LIMIT`` removes those rows too) always take ``mjx.step``.

The constraint rows of the data after a skipped step are zeros (``efc_force`` is what
the solver gives for inactive rows; nothing in nacjax reads the others).
"""

from __future__ import annotations

import contextlib
import contextvars

import jax
import jax.numpy as jnp
import numpy as np

from nacjax._mjx import mjx

ROLLOUTS = "rollouts"  # the axis name of a batch of rollouts (jax.vmap's axis_name)
_AXIS: contextvars.ContextVar[str | None] = contextvars.ContextVar("nacjax_rollouts", default=None)

_HINGE, _SLIDE, _BALL = 3, 2, 1  # mjtJoint


@contextlib.contextmanager
def _batched():
    token = _AXIS.set(ROLLOUTS)
    try:
        yield
    finally:
        _AXIS.reset(token)


def vmap_rollouts(fn, in_axes=0, out_axes=0, skip_idle_limits: bool | None = None):
    """``jax.vmap(fn)`` over a batch of rollouts, its axis named :data:`ROLLOUTS`, so that
    the plant's steps inside decide for the whole batch whether the joint-limit rows
    are needed (see the module docstring).

    ``skip_idle_limits``: ``None`` (default) skips them on an accelerator and not on the
    CPU, where tracing the tick twice more than doubles an MJX program's compile time
    (the plant alone at batch 64 on 2 cores: 18 s against 8 s) for a 1.5× faster run
    (2.0 s against 3.0 s), and the CPU's default physics is MuJoCo C anyway; ``True``
    or ``False`` decides."""
    mapped = jax.vmap(fn, in_axes=in_axes, out_axes=out_axes, axis_name=ROLLOUTS)

    def batched(*args):
        skip = skip_idle_limits
        if skip is None:
            skip = jax.default_backend() != "cpu"
        if not skip:
            return mapped(*args)
        with _batched():  # read while tracing
            return mapped(*args)

    return batched


def _limited_joints(m) -> np.ndarray | None:
    """Ids of the slide and hinge joints with limit rows; ``None`` where skipping them
    cannot be decided from joint positions alone (ball or tendon limits) or where there
    is nothing to skip."""
    try:
        if int(m.opt.disableflags) & int(mjx.DisableBit.LIMIT):
            return None
    except (AttributeError, TypeError):
        return None
    jtype, limited = np.asarray(m.jnt_type), np.asarray(m.jnt_limited, bool)
    if np.any(limited & (jtype == _BALL)) or np.any(np.asarray(m.tendon_limited, bool)):
        return None
    ids = np.nonzero(limited & np.isin(jtype, (_HINGE, _SLIDE)))[0]
    return ids if ids.size else None


def limit_active(m, data, ids) -> jnp.ndarray:
    """Whether any of the joints ``ids`` has an active limit row in a step from ``data``."""
    q = data.qpos[jnp.asarray(m.jnt_qposadr)[ids]]
    rng = jnp.asarray(m.jnt_range)[ids]
    dist = jnp.minimum(q - rng[:, 0], rng[:, 1] - q) - jnp.asarray(m.jnt_margin)[ids]
    return jnp.any(dist < 0)


def _without_limits(m):
    """``m`` with ``DisableBit.LIMIT`` set, or ``None`` where this MJX's model cannot be
    changed so (then every step builds the rows)."""
    try:
        flags = m.opt.disableflags | mjx.DisableBit.LIMIT
        return m.replace(opt=m.opt.replace(disableflags=flags))
    except (AttributeError, TypeError, ValueError):
        return None


def _restructured(data, template):
    """``data``'s leaves in ``template``'s structure, those whose shape differs (the
    constraint rows) taken from ``template``."""
    leaves = [
        x if np.shape(x) == np.shape(t) else t
        for x, t in zip(jax.tree.leaves(data), jax.tree.leaves(template), strict=True)
    ]
    return jax.tree.unflatten(jax.tree.structure(template), leaves)


def tick(m, substeps):
    """One control tick's substeps, ``substeps(mjx_step) -> (data, drive, hit)`` with
    ``mjx_step(m, data, hit) -> (data, hit)``; returns ``(data, drive)``.

    Inside :func:`vmap_rollouts`, the tick is first stepped without the joint-limit rows,
    ``hit`` recording whether any substep started with an active row; where one did in
    any rollout of the batch, the tick is stepped again with them (one ``lax.cond`` a
    tick for the whole batch). Elsewhere every substep is ``mjx.step``.
    """
    axis = _AXIS.get()
    ids = None if axis is None else _limited_joints(m)

    def full(m_, d, hit):
        return mjx.step(m_, d), hit

    free_model = None if ids is None else _without_limits(m)
    if free_model is None:
        return substeps(full)[:2]
    free_data = mjx.make_data(free_model)

    def free(m_, d, hit):
        zeros = jax.tree.map(jnp.zeros_like, d)
        out = mjx.step(free_model, _restructured(d, free_data))
        return _restructured(out, zeros), hit | limit_active(m_, d, ids)

    data, drive, hit = substeps(free)
    hit = jax.lax.psum(hit.astype(jnp.int32), axis) > 0
    return jax.lax.cond(hit, lambda: substeps(full)[:2], lambda: (data, drive))
