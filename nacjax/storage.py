"""Files that are whole or absent: atomic writes (a temporary file in the same folder,
flushed and renamed into place) and ``.npz`` reads that never unpickle.

A run killed mid-write leaves the previous file or none, never half of one; a file
that is damaged anyway (a disk error, a copy cut short) reads as absent.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file, ``fsync`` and a rename.

    The file gets the mode a plain ``open`` would give it (``0o666`` less the umask),
    not the temporary file's ``0o600``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode())


def write_json(path: str | Path, obj) -> Path:
    """``obj`` as indented JSON (NaN allowed), atomically."""
    return write_text_atomic(path, json.dumps(obj, indent=1, allow_nan=True) + "\n")


def save_npz(path: str | Path, meta: dict | None = None, **arrays) -> Path:
    """``arrays`` (and a JSON ``meta`` dict) as one ``.npz``, atomically."""
    buf = io.BytesIO()
    if meta is not None:
        arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(buf, **arrays)
    return write_bytes_atomic(path, buf.getvalue())


def load_npz(path: str | Path) -> tuple[dict, dict] | None:
    """``(arrays, meta)`` of a file written by :func:`save_npz`; ``None`` if the file is
    missing or cannot be read whole (never unpickles)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(bytes(arrays.pop("__meta__", np.zeros(0, np.uint8))).decode() or "{}")
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    return arrays, meta


def flatten(tree: dict, prefix: str = "") -> dict:
    """``{'a': {'b': 1}, 'c': 2}`` -> ``{'a.b': 1, 'c': 2}`` (nested dicts to dotted keys)."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def fingerprint(*parts) -> str:
    """A short hash of JSON-able parts and arrays: what a saved partial result was made from."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray):
            h.update(str((p.dtype, p.shape)).encode())
            h.update(np.ascontiguousarray(p).tobytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def machine() -> str:
    """The CPU this runs on, as results record it: model, vector extensions that change
    XLA:CPU's code (and so float32 rounding), core count."""
    import platform

    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
                break
    except OSError:
        pass
    isa = "avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else "baseline"
    return f"{model} ({isa}), {os.cpu_count()} CPUs"
