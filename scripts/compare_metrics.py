"""Are two runs' numbers the same? Every number of two ``metrics.json`` files (wall and
compile times left out), compared exactly (NaN equal to NaN).

    python scripts/compare_metrics.py runs/a/metrics.json runs/b/metrics.json

Prints how many numbers each holds and which differ (with the largest relative
difference); exits 1 if any does.
"""

from __future__ import annotations

import json
import math
import sys


def flat(d, prefix: str = "") -> dict:
    if isinstance(d, dict):
        return {k: v for key, x in d.items() for k, v in flat(x, f"{prefix}.{key}").items()}
    if isinstance(d, list):
        return {k: v for i, x in enumerate(d) for k, v in flat(x, f"{prefix}[{i}]").items()}
    return {prefix: d}


def timing(key: str) -> bool:
    return any(w in key for w in ("wall", "seconds", "compile_s", "run_s", "us_per"))


def same(u, v) -> bool:
    """Equal, NaN taken as equal to NaN (a run that diverged on both sides)."""
    both_nan = isinstance(u, float) and isinstance(v, float) and math.isnan(u) and math.isnan(v)
    return both_nan or u == v


def main(a: str, b: str) -> int:
    x, y = (flat(json.load(open(p))) for p in (a, b))
    keys = sorted(k for k in set(x) | set(y) if not timing(k))
    differ = [k for k in keys if not same(x.get(k), y.get(k))]
    print(f"{len(keys)} numbers compared (times left out); {len(differ)} differ")
    worst = 0.0
    for k in differ[:20]:
        u, v = x.get(k), y.get(k)
        if isinstance(u, float) and isinstance(v, float) and math.isfinite(u) and u:
            worst = max(worst, abs(u - v) / abs(u))
        print(f"  {k}: {u!r} -> {v!r}")
    if differ:
        print(f"largest relative difference among those shown: {worst:.3g}")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:3]))
