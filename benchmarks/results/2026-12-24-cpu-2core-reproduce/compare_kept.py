"""Two folders of metrics kept by ``scripts/reproduce.py --keep`` (one per code
version, same machine), compared number by number: ``python compare_kept.py A B``
prints a Markdown row per folder with how many numbers differ (``wall_s`` aside)."""

import json
import pathlib
import sys

a, b = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])


def nums(t, p=""):
    if isinstance(t, dict):
        for k, v in t.items():
            if k != "wall_s":
                yield from nums(v, f"{p}.{k}")
    elif isinstance(t, list):
        for i, v in enumerate(t):
            yield from nums(v, f"{p}[{i}]")
    else:
        yield p, t


rows = []
for f in sorted(a.glob("*.json")):
    g = b / f.name
    if not g.exists():
        rows.append((f.stem, "not rerun on today's code", ""))
        continue
    x, y = dict(nums(json.loads(f.read_text()))), dict(nums(json.loads(g.read_text())))
    diff = [k for k in x if k in y and x[k] != y[k] and not (x[k] != x[k] and y[k] != y[k])]
    rows.append(
        (
            f.stem,
            len(x),
            f"{len(diff)} differ"
            + (f" (first {diff[0]}: {x[diff[0]]} -> {y[diff[0]]})" if diff else ""),
        )
    )
for r in rows:
    print("|", " | ".join(map(str, r)), "|")
