"""JAX's persistent compilation cache, in nacjax's cache folder by default.

A compiled program is written to ``$NACJAX_CACHE/xla`` (default
``~/.cache/nacjax/xla``), so that the same command run a second time loads its programs
instead of compiling them. ``NACJAX_COMPILE_CACHE=0`` turns it off; a
``JAX_COMPILATION_CACHE_DIR`` of one's own is kept. Only programs whose compile took at
least JAX's threshold (``jax_persistent_cache_min_compile_time_secs``, 1 s) are written.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from nacjax._native import cache_dir

OFF = "NACJAX_COMPILE_CACHE"  # "0": no persistent cache
DIR = "JAX_COMPILATION_CACHE_DIR"  # JAX's own variable


def persistent_cache_by_default() -> Path | None:
    """Point JAX's persistent compilation cache at ``$NACJAX_CACHE/xla`` unless
    ``NACJAX_COMPILE_CACHE=0`` or ``JAX_COMPILATION_CACHE_DIR`` is set; returns the
    folder in force (``None``: off).

    Sets the variable (JAX reads it when first imported, and child processes inherit
    it), and JAX's config where JAX is already imported; imports nothing itself."""
    if os.environ.get(OFF, "1") == "0":
        return None
    if os.environ.get(DIR):
        return Path(os.environ[DIR])
    path = cache_dir() / "xla"
    os.environ[DIR] = str(path)
    if "jax" in sys.modules:
        sys.modules["jax"].config.update("jax_compilation_cache_dir", str(path))
    return path
