"""A call from a compiled program to a NumPy function on the host, at a small cost.

``jax.pure_callback`` places every argument on the CPU device as a ``jax.Array``
before the Python function sees it (``device_put`` of each argument, each call):
measured inside a ``lax.scan`` on the 2-core CPU machine that is ~0.5 ms a call,
against well under 0.1 ms for the call itself. :func:`host_call` is the same
primitive without that step: ``fn`` gets the NumPy arrays XLA hands over and
returns NumPy arrays. Under ``vmap`` every argument gets the batch axis in front
(``vmap_method='broadcast_all'`` of ``pure_callback``), so ``fn`` must accept
leading batch axes. No derivatives: differentiating one raises ``ValueError`` with
the caller's ``no_derivative`` message.

It lowers through JAX's own callback emitter (``jax._src.callback``); where a JAX
version does not have it, :func:`host_call` falls back to ``jax.pure_callback``,
with the same results, slower.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

try:  # JAX internals: the emitter ``pure_callback`` lowers through
    from jax._src import callback as _callback
    from jax._src import core as _core
    from jax._src import dispatch as _dispatch
    from jax._src.interpreters import batching
    from jax.extend.core import Primitive
    from jax.interpreters import ad, mlir

    _emit = _callback.emit_python_callback
    _op_sharding = _callback._callback_op_sharding
    _at_front = batching.bdim_at_front
except (ImportError, AttributeError):  # pragma: no cover - other JAX versions
    _emit = None


def host_call(fn, result_shapes, *args, no_derivative: str = "a host call has no derivative"):
    """``fn(*numpy_args) -> tuple of numpy arrays`` of ``result_shapes``
    (``jax.ShapeDtypeStruct``), called from inside a compiled program."""
    result_shapes = tuple(result_shapes)
    if _emit is None:
        return jax.pure_callback(
            lambda *xs: fn(*(np.asarray(x) for x in xs)),
            result_shapes,
            *args,
            vmap_method="broadcast_all",
        )
    return tuple(_host_p.bind(*args, fn=fn, shapes=result_shapes, why=no_derivative))


if _emit is not None:
    _host_p = Primitive("nacjax_host_call")
    _host_p.multiple_results = True
    _host_p.def_impl(functools.partial(_dispatch.apply_primitive, _host_p))

    @_host_p.def_abstract_eval
    def _abstract(*avals, fn, shapes, why):
        del avals, fn, why
        return [_core.ShapedArray(s.shape, s.dtype) for s in shapes]

    def _lower(ctx, *args, fn, shapes, why):
        del why

        def call(*xs):
            out = fn(*xs)
            return tuple(
                np.ascontiguousarray(np.asarray(o, s.dtype).reshape(s.shape))
                for o, s in zip(out, shapes, strict=True)
            )

        sharding = _op_sharding(ctx.module_context.axis_context, None, ctx.avals_out)
        result, _, _ = _emit(
            ctx,
            call,
            None,
            list(args),
            ctx.avals_in,
            ctx.avals_out,
            has_side_effect=False,
            returns_token=False,
            sharding=sharding,
        )
        return result

    mlir.register_lowering(_host_p, _lower)

    def _batch(args, dims, fn, shapes, why):
        pairs = list(zip(args, dims, strict=True))
        size = next(a.shape[d] for a, d in pairs if d is not None)
        args = [_at_front(a, d, size) for a, d in pairs]
        shapes = tuple(jax.ShapeDtypeStruct((size, *s.shape), s.dtype) for s in shapes)
        return _host_p.bind(*args, fn=fn, shapes=shapes, why=why), [0] * len(shapes)

    batching.primitive_batchers[_host_p] = _batch

    def _no_jvp(primals, tangents, fn, shapes, why):
        raise ValueError(why)

    ad.primitive_jvps[_host_p] = _no_jvp
