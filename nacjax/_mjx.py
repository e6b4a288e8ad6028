"""``mujoco.mjx``, imported once without its import-time chatter.

MJX prints "Failed to import warp" when the optional Warp backend is absent and
emits deprecation warnings on import; nacjax uses the JAX backend only.
"""

import contextlib
import functools
import io
import warnings

import jax

with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
    warnings.simplefilter("ignore")
    from mujoco import mjx

__all__ = [
    "PHYSICS_PRECISION",
    "cinert_of",
    "full_precision",
    "mjx",
    "with_cinert",
    "without_body_inertia",
]

# The matrix-product precision physics is traced with: full float32. XLA's GPU default
# computes float32 products in TF32 (10 mantissa bits), fast for networks but a
# relative error of about 1e-3 per product in the dynamics (mass matrix, its
# factorisation, the constraint solver, inverse dynamics). The CPU computes every
# precision in float32 alike. A benchmark may set this before tracing to time the
# default ("default").
PHYSICS_PRECISION = "highest"


def full_precision(fn):
    """``fn`` traced with float32 matrix products at :data:`PHYSICS_PRECISION`
    (a network traced inside it, too; the controller's network is traced outside)."""

    @functools.wraps(fn)
    def traced(*args, **kwargs):
        with jax.default_matmul_precision(PHYSICS_PRECISION):
            return fn(*args, **kwargs)

    return traced


def cinert_of(data):
    """The composite-frame inertias ``(nbody, 10)`` of MJX data (across MJX versions,
    where ``cinert`` is on the data or on its backend part)."""
    impl = getattr(data, "_impl", None)
    if impl is not None and hasattr(impl, "cinert"):
        return impl.cinert
    return data.cinert


def with_cinert(data, cinert):
    """MJX data with its composite-frame inertias replaced: the next ``mjx.rne`` or
    ``mjx.crb`` sees those bodies."""
    impl = getattr(data, "_impl", None)
    if impl is not None and hasattr(impl, "cinert"):
        return data.tree_replace({"_impl.cinert": cinert})
    return data.replace(cinert=cinert)


def without_body_inertia(data, body: int):
    """MJX data with body ``body``'s composite-frame inertia (``cinert``) zeroed: the
    next ``mjx.rne`` sees the tree without that body's mass."""
    return with_cinert(data, cinert_of(data).at[body].set(0.0))
