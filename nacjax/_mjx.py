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

__all__ = ["mjx"]
