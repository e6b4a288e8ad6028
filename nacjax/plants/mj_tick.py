"""The MuJoCo C tick compiled into the program: an XLA FFI handler (``mj_tick.cc``)
that steps the substeps of a control tick with no call back into Python.

The handler does what :func:`nacjax.plants.mujoco_host.tick_host` does, in C++ against
the ``libmujoco`` that the ``mujoco`` package ships: the same words in and out, the
same model per rollout with its fields written where they changed, the same
friction torque from each substep's velocity. A batch is split over XLA's CPU
thread pool.

It is built on first use with the system's C++ compiler (``$CXX``, else ``c++``)
against the headers of the installed ``jaxlib`` and ``mujoco``, into
``$NACJAX_CACHE`` (default ``~/.cache/nacjax``; the temporary directory where that
cannot be written), keyed by the source and both
versions; later processes load the built library, and a new build removes the
older ones. Where no compiler is found or the
build fails, the C path keeps the Python host call, with one warning saying why.
``NACJAX_C_TICK=python`` chooses the host call (for comparing the two).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.metadata
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax.plants import tick_layout

TARGET = "nacjax_mj_tick"
SOURCE = Path(__file__).with_name("mj_tick.cc")


def wanted() -> bool:
    """Whether the compiled tick is asked for (``NACJAX_C_TICK`` is not ``python``)."""
    return os.environ.get("NACJAX_C_TICK", "ffi") != "python"


def _cache_dir() -> Path:
    """``$NACJAX_CACHE``, else ``~/.cache/nacjax``; a folder in the temporary
    directory where that one cannot be written."""
    first = Path(os.environ.get("NACJAX_CACHE") or Path.home() / ".cache" / "nacjax")
    try:
        first.mkdir(parents=True, exist_ok=True)
        if os.access(first, os.W_OK):
            return first
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / f"nacjax-{os.getuid()}"


def _mujoco_dir() -> Path:
    import mujoco

    return Path(mujoco.__file__).parent


def _build(out: Path) -> None:
    """Compile ``SOURCE`` into the shared library ``out`` (atomically)."""
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        raise RuntimeError("no C++ compiler found (set CXX)")
    mj = _mujoco_dir()
    libs = sorted(mj.glob("libmujoco.so*"))
    if not libs:
        raise RuntimeError(f"no libmujoco.so in {mj}")
    out.parent.mkdir(parents=True, exist_ok=True)
    include = Path(tempfile.mkdtemp(dir=out.parent))  # the generated word layout
    (include / "tick_layout.h").write_text(tick_layout.header())
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
    os.close(fd)
    cmd = [
        cxx,
        "-O2",
        "-std=c++17",
        "-shared",
        "-fPIC",
        "-w",
        f"-I{jax.ffi.include_dir()}",
        f"-I{mj / 'include'}",
        f"-I{include}",
        str(SOURCE),
        "-o",
        tmp,
        str(libs[0]),
        f"-Wl,-rpath,{mj}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True)
    shutil.rmtree(include, ignore_errors=True)
    if done.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"{cxx} failed: {done.stderr.strip()[-2000:]}")
    os.replace(tmp, out)


def _prune(kept: Path) -> None:
    """Remove the other builds in ``kept``'s folder (other sources or versions; a
    process that has one loaded keeps its mapping, and one that needs it builds it
    again)."""
    for old in kept.parent.glob("mj_tick-*.so"):
        if old != kept:
            try:
                old.unlink()
            except OSError:
                pass


@functools.lru_cache(maxsize=1)
def library() -> ctypes.CDLL | None:
    """The built handler library, registered with XLA; ``None`` (after one warning)
    where it cannot be built."""
    versions = "-".join(importlib.metadata.version(p) for p in ("jaxlib", "mujoco"))
    source = SOURCE.read_bytes() + tick_layout.header().encode() + versions.encode()
    key = hashlib.sha256(source).hexdigest()[:16]
    path = _cache_dir() / f"mj_tick-{key}.so"
    try:
        if not path.exists():
            _build(path)
            _prune(path)
        lib = ctypes.CDLL(str(path))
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
        _registered.append(str(path))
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
