"""The MuJoCo C tick compiled into the program: an XLA FFI handler (``mj_tick.cc``)
that steps the substeps of a control tick with no call back into Python.

The handler does what :func:`nacjax.plants.mujoco_host.tick_host` does, in C++ against
the ``libmujoco`` that the ``mujoco`` package ships: the same words in and out, the
same model per rollout with its fields written where they changed, the same
friction torque from each substep's velocity. A batch is split over XLA's CPU
thread pool.

It is built on first use (:mod:`nacjax._native`: the system's C++ compiler, a cache
keyed by the source) against the headers of the installed ``jaxlib`` and ``mujoco``,
and keyed by both versions too. Where no compiler is found or the build fails, the C
path keeps the Python host call, with one warning saying why.
``NACJAX_C_TICK=python`` chooses the host call (for comparing the two).
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import os
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _native
from nacjax.plants import tick_layout

TARGET = "nacjax_mj_tick"
SOURCE = Path(__file__).with_name("mj_tick.cc")


def wanted() -> bool:
    """Whether the compiled tick is asked for (``NACJAX_C_TICK`` is not ``python``)."""
    return os.environ.get("NACJAX_C_TICK", "ffi") != "python"


def _mujoco_dir() -> Path:
    import mujoco

    return Path(mujoco.__file__).parent


def _flags() -> list[str]:
    """Against the installed ``jaxlib``'s FFI headers and the ``mujoco`` package's
    library."""
    mj = _mujoco_dir()
    libs = sorted(mj.glob("libmujoco.so*"))
    if not libs:
        raise RuntimeError(f"no libmujoco.so in {mj}")
    include = [f"-I{jax.ffi.include_dir()}", f"-I{mj / 'include'}"]
    return ["-O2", *include, str(libs[0]), f"-Wl,-rpath,{mj}"]


@functools.lru_cache(maxsize=1)
def library() -> ctypes.CDLL | None:
    """The built handler library, registered with XLA; ``None`` (after one warning)
    where it cannot be built."""
    versions = "-".join(importlib.metadata.version(p) for p in ("jaxlib", "mujoco"))
    try:
        headers = {"tick_layout.h": tick_layout.header()}
        lib = _native.load("mj_tick", SOURCE, headers, _flags(), depends=versions)
    except (OSError, RuntimeError) as e:
        warnings.warn(
            f"nacjax: the compiled MuJoCo C tick is not available ({e}); the C physics "
            "path calls back into Python instead (slower, same results)",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    lib.nacjax_pool_new.restype = ctypes.c_int64
    lib.nacjax_pool_new.argtypes = [ctypes.c_void_p]
    if not _registered:  # once per process, whichever library object loaded it
        jax.ffi.register_ffi_target(TARGET, jax.ffi.pycapsule(lib.NacjaxMjTick), platform="cpu")
        _registered.append(lib._name)
    return lib


_registered: list[str] = []


def available() -> bool:
    """Whether ticks of the C path lower to the compiled handler here: asked for, the
    default backend a CPU, and the library built."""
    return wanted() and jax.default_backend() == "cpu" and library() is not None


def pool_number(models) -> int:
    """The handler's pool for a :class:`nacjax.plants.mujoco_host.Models` (made once;
    it points at the base model, which ``models`` keeps alive)."""
    if models.ffi_pool is None:
        models.ffi_pool = int(library().nacjax_pool_new(models.base._address))
    return models.ffi_pool


def tick(models, words, body: int, n_sub: int, drive: bool, no_derivative: str):
    """The tick's output words ``(2 S + 3 n,)``, ``(2 S + 6 n,)`` with the drive, from
    its input words (any leading batch axes under ``vmap``)."""
    number = pool_number(models)
    width = models.words + (6 if drive else 3) * models.n

    @jax.custom_jvp
    def call(x):
        return jax.ffi.ffi_call(
            TARGET,
            jax.ShapeDtypeStruct(x.shape[:-1] + (width,), jnp.uint32),
            vmap_method="broadcast_all",
        )(
            x,
            pool=np.int64(number),
            body=np.int64(body),
            n_sub=np.int64(n_sub),
            drive=np.int64(drive),
        )

    @call.defjvp
    def _no_jvp(primals, tangents):
        raise ValueError(no_derivative)

    return call(words)
