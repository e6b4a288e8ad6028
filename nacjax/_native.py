"""Shared libraries built from the package's C++ sources on first use.

A source is compiled with the system's C++ compiler (``$CXX``, else ``c++``) into
``$NACJAX_CACHE`` (default ``~/.cache/nacjax``; the temporary directory where that
cannot be written), under a name keyed by the source, its generated headers and
whatever else the caller says the build depends on; later processes load the built
library, and a new build removes the older ones of the same stem.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path


def cache_dir() -> Path:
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


def _compile(source: Path, out: Path, headers: dict[str, str], flags: list[str]) -> None:
    """Compile ``source`` into the shared library ``out`` (atomically)."""
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        raise RuntimeError("no C++ compiler found (set CXX)")
    out.parent.mkdir(parents=True, exist_ok=True)
    include = Path(tempfile.mkdtemp(dir=out.parent))  # the generated headers
    for name, text in headers.items():
        (include / name).write_text(text)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
    os.close(fd)
    cmd = [cxx, "-std=c++17", "-shared", "-fPIC", "-w", f"-I{include}", str(source), "-o", tmp]
    done = subprocess.run(cmd + flags, capture_output=True, text=True)
    shutil.rmtree(include, ignore_errors=True)
    if done.returncode != 0:
        os.unlink(tmp)
        raise RuntimeError(f"{cxx} failed: {done.stderr.strip()[-2000:]}")
    os.replace(tmp, out)


def _prune(kept: Path, stem: str) -> None:
    """Remove the other builds of ``stem`` in ``kept``'s folder (a process that has one
    loaded keeps its mapping, and one that needs it builds it again)."""
    for old in kept.parent.glob(f"{stem}-*.so"):
        if old != kept:
            try:
                old.unlink()
            except OSError:
                pass


def load(
    stem: str,
    source: Path,
    headers: dict[str, str] | None = None,
    flags: list[str] | None = None,
    depends: str = "",
) -> ctypes.CDLL:
    """The library built from ``source`` (with the generated ``headers``, name →
    text, on its include path, and the compiler's ``flags``), building it first
    where the cache has none for this key. Raises ``RuntimeError`` or ``OSError``
    where it cannot be built or loaded."""
    headers, flags = headers or {}, flags or []
    key_text = source.read_bytes() + "".join(headers.values()).encode()
    key_text += " ".join(flags).encode() + depends.encode()
    path = cache_dir() / f"{stem}-{hashlib.sha256(key_text).hexdigest()[:16]}.so"
    if not path.exists():
        _compile(source, path, headers, flags)
        _prune(path, stem)
    return ctypes.CDLL(str(path))
