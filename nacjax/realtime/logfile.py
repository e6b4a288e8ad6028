"""A log written row by row as a run goes, readable up to the last whole row after a
crash: one JSON header line (the columns and their widths), then float64 rows.

    log = LogWriter(path, {"t": 1, "q": 7})
    log.write(t=0.01, q=q)          # a row (flushed to the file every ``flush_every`` rows)
    log.close()
    read_log(path)                  # {"t": (rows, 1), "q": (rows, 7)}
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


class LogWriter:
    def __init__(self, path: str | Path, columns: dict[str, int], flush_every: int = 50, meta=None):
        self.path = Path(path)
        self.columns = dict(columns)
        self.width = sum(self.columns.values())
        self.flush_every = max(1, int(flush_every))
        self._rows: list[np.ndarray] = []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        header = {"columns": self.columns, "dtype": "<f8", "meta": meta or {}}
        os.write(self._fd, (json.dumps(header) + "\n").encode())

    def write(self, **values) -> None:
        row = np.empty(self.width)
        at = 0
        for name, size in self.columns.items():
            row[at : at + size] = np.ravel(values.get(name, np.nan))
            at += size
        self._rows.append(row)
        if len(self._rows) >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the rows held so far (each write whole: a crash loses no written row)."""
        if self._rows:
            os.write(self._fd, np.asarray(self._rows, "<f8").tobytes())
            self._rows.clear()

    def close(self) -> None:
        if self._fd is not None:
            self.flush()
            os.close(self._fd)
            self._fd = None


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a log written by :class:`LogWriter` (``meta`` under ``'meta'``), up
    to its last whole row."""
    data = Path(path).read_bytes()
    line, _, body = data.partition(b"\n")
    header = json.loads(line)
    columns = header["columns"]
    width = sum(columns.values())
    rows = len(body) // (8 * width)
    table = np.frombuffer(body[: rows * 8 * width], "<f8").reshape(rows, width)
    out, at = {"meta": header.get("meta", {})}, 0
    for name, size in columns.items():
        out[name] = table[:, at : at + size]
        at += size
    return out
