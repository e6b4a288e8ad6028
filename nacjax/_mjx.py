"""``mujoco.mjx``, imported once without its import-time chatter.

MJX prints "Failed to import warp" when the optional Warp backend is absent and
emits deprecation warnings on import; nacjax uses the JAX backend only.
"""

import contextlib
import io
import warnings

with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
    warnings.simplefilter("ignore")
    from mujoco import mjx

__all__ = ["cinert_of", "mjx", "with_cinert", "without_body_inertia"]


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
