"""A sweep's result files: ``results.csv``, ``results.json``, the summary and figures."""

from __future__ import annotations

import csv
import io
import time

import jax

from nacjax.storage import write_json, write_text_atomic
from nacjax.sweep.ratio import PAYLOAD_PATH, RATIO_PATH, best_per, grid_key


def write_results(out, scenario, base, grid, points, configs, rows, n_groups, wall):
    windows = base.windows()
    wnames = [f"frob_{a:g}_{b:g}" for a, b in windows]
    keys = list(grid)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            *keys,
            "ratio",
            *wnames,
            "max_abs_error",
            "a_norm_end",
            "n_updates",
            "n_accepted",
            "diverged",
        ]
    )
    table = []
    for p, c, r in zip(points, configs, rows, strict=True):
        ratio = c.schedule.slow_period_s * c.run.control_hz
        w.writerow(
            [
                *(p[k] for k in keys),
                f"{ratio:g}",
                *(f"{x:.6g}" for x in r["frobenius"]),
                f"{r['max_abs_error']:.6g}",
                f"{r['a_norm_end']:.6g}",
                r["n_updates"],
                r["n_accepted"],
                int(r["diverged"]),
            ]
        )
        table.append({**p, "ratio": ratio, **r})
    write_text_atomic(out / "results.csv", buf.getvalue())
    write_json(out / "results.json", {"windows": windows, "rows": table})
    ok = [t for t in table if not t["diverged"]]
    best = min(ok, key=lambda t: t["frobenius"][-1]) if ok else None
    summary = {
        "scenario": scenario,
        "n_points": len(points),
        "n_compilations": n_groups,
        "n_diverged": sum(t["diverged"] for t in table),
        "wall_s": wall,
        "windows": windows,
        "best": {k: v for k, v in best.items() if k in (*grid, "ratio", "frobenius")}
        if best
        else {},
        "columns": {
            "ratio": "the regressor update period in control ticks "
            "(schedule.slow_period_s x run.control_hz)",
            "frob_A_B": "Frobenius norm of the tracking error over [A, B) s (rad)",
        },
        "device": jax.devices()[0].device_kind,
        "date": time.strftime("%Y-%m-%d"),
    }
    ratio, payload = grid_key(base, grid, RATIO_PATH), grid_key(base, grid, PAYLOAD_PATH)
    if ratio and payload:
        summary["best_ratio_per_payload"] = best_per(table, payload, ratio)
    return summary


def write_figures(out, base, grid, points, rows, heatmap):
    from nacjax.plotting import heatmap_figure, ratio_figure

    table = [{**p, **r} for p, r in zip(points, rows, strict=True)]
    ratio = grid_key(base, grid, RATIO_PATH)
    if ratio:
        ratio_figure(out / "error_vs_ratio.png", table, ratio, grid_key(base, grid, PAYLOAD_PATH))
    multi = [k for k, v in grid.items() if len(v) > 1]
    numeric = multi and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in grid[multi[0]]
    )
    if len(multi) == 1 and multi[0] != ratio and numeric:  # one axis: the error along it
        xs = [x for x in grid[multi[0]]]
        log = min(xs) > 0 and max(xs) / min(xs) >= 10
        ratio_figure(out / f"error_vs_{multi[0]}.png", table, multi[0], None, multi[0], log)
    axes = heatmap or _default_heatmap(grid)
    if axes:
        heatmap_figure(out / f"heatmap_{axes[0]}_{axes[1]}.png", table, *axes)


def _default_heatmap(grid):
    multi = [k for k, v in grid.items() if len(v) > 1]
    return tuple(multi[:2]) if len(multi) >= 2 else None
