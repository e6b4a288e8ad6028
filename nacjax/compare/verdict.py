"""The comparison's verdict on nacjax's recommended method (:data:`RECOMMENDED`): in each
condition whether it ends lowest (the last window, tuned, median over the held-out
references, :func:`nacjax.compare.report.final`) among the one-run methods, and whether
its effort (the command − reference RMS, median over the held-out references) is within
:data:`EFFORT_MARGIN` of the lowest-effort adaptive row; and what each of its parts buys,
measured as the method that lacks that part alone (:data:`PARTS`)."""

from __future__ import annotations

import math

from nacjax.compare.report import final

RECOMMENDED = "rigid-plus-desired"
EFFORT_MARGIN = 0.10  # its effort at most 10 % above the lowest adaptive row's
# the recommended method's parts, each as the method that lacks them alone:
# (parts, method, what)
PARTS = (
    ("springs", "rigid-friction-desired", "no spring columns"),
    ("springs, friction", "slotine-li-desired", "the rigid-body columns alone"),
    ("springs, form", "rigid-friction", "no spring columns, at the measured motion"),
    ("springs, friction, form", "slotine-li", "Slotine-Li as published"),
)


def _command_rms(r, cond):
    effort = r["conditions"][cond]["tuned"].get("effort") or {}
    return effort.get("command_rms")


def verdict(results: dict, conditions, name: str = RECOMMENDED) -> dict | None:
    """``{"method", "conditions": {cond: ...}, "lowest_everywhere", "effort_within",
    "parts"}`` for method ``name`` among ``results`` (``None`` where it did not run)."""
    if name not in results:
        return None
    per, parts = {}, {}
    for cond in conditions:
        finals = {n: final(r, cond) for n, r in results.items()}
        best = min(finals, key=finals.get)
        mine = finals[name]
        efforts = {n: _command_rms(r, cond) for n, r in results.items() if n != "pd"}
        known = [v for v in efforts.values() if v is not None]
        low = min(known) if known else None
        ratio = efforts[name] / low if low and efforts[name] is not None else None
        per[cond] = {
            "error": mine,
            "lowest": best if finals[best] < mine else name,
            "lowest_error": min(finals[best], mine),
            "is_lowest": bool(mine <= finals[best]),
            "command_rms": efforts[name],
            "lowest_command_rms": low,
            "effort_ratio": ratio,
            "effort_within": ratio is not None and ratio <= 1 + EFFORT_MARGIN,
        }
        parts[cond] = {
            part: 100 * (finals[peer] / mine - 1) if math.isfinite(finals[peer]) else None
            for part, peer, _ in PARTS
            if peer in finals
        }
    return {
        "method": name,
        "conditions": per,
        "lowest_everywhere": all(x["is_lowest"] for x in per.values()),
        "effort_within": all(x["effort_within"] for x in per.values()),
        "parts": parts,
    }


def lines(v: dict | None) -> list[str]:
    """The verdict as ``table.md``'s section (nothing where the method did not run)."""
    if v is None:
        return []
    name = v["method"]
    out = [
        "",
        f"## The recommended method: {name}",
        "",
        f"Lowest in every condition: **{'yes' if v['lowest_everywhere'] else 'no'}**; effort "
        f"(command − reference RMS) within {100 * EFFORT_MARGIN:.0f} % of the lowest adaptive "
        f"row's in every condition: **{'yes' if v['effort_within'] else 'no'}**. Each part as "
        "the method without it, its error against the recommended one's (+50 %: 50 % "
        "higher without the part): "
        + "; ".join(f"{part}: {peer} ({what})" for part, peer, what in PARTS)
        + ".",
        "",
        "| condition | error (rad) | lowest | effort ratio | "
        + " | ".join(f"without {p[0]} %" for p in PARTS)
        + " |",
        "|---|---|---|---|" + "---|" * len(PARTS),
    ]
    for cond, x in v["conditions"].items():
        lowest = "itself" if x["is_lowest"] else f"{x['lowest']} ({x['lowest_error']:.3f})"
        ratio = "" if x["effort_ratio"] is None else f"{x['effort_ratio']:.3f}"
        parts = [v["parts"][cond].get(p[0]) for p in PARTS]
        cells = " | ".join("" if d is None else f"{d:+.0f}" for d in parts)
        out.append(f"| {cond} | {x['error']:.3f} | {lowest} | {ratio} | {cells} |")
    return out
