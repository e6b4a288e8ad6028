"""The comparison's verdict on nacjax's recommended method (:func:`recommended`, one of
:data:`CANDIDATES`, chosen on the training references alone): in each
condition whether it ends lowest (the last window, tuned, median over the held-out
references, :func:`nacjax.compare.report.final`) among the one-run methods, and whether
its effort (the command − reference RMS, median over the held-out references) is within
:data:`EFFORT_MARGIN` of the lowest-effort adaptive row; and what each of its parts buys,
measured as the method that lacks that part alone (:data:`PARTS`)."""

from __future__ import annotations

import math

from nacjax.compare.report import final

# nacjax's own methods; the recommended one is the candidate with the lowest training
# score (:func:`training_score`): chosen on the training references alone
CANDIDATES = ("rigid-plus", "rigid-plus-desired")
EFFORT_MARGIN = 0.10  # its effort at most 10 % above the lowest adaptive row's
# each candidate's parts, each as the method that lacks them alone: (parts, method, what)
PARTS = {
    "rigid-plus": (
        ("springs", "rigid-friction", "no spring columns"),
        ("springs, friction", "slotine-li", "Slotine-Li as published"),
        ("form", "rigid-plus-desired", "along the reference"),
    ),
    "rigid-plus-desired": (
        ("springs", "rigid-friction-desired", "no spring columns"),
        ("springs, friction", "slotine-li-desired", "the rigid-body columns alone"),
        ("form", "rigid-plus", "at the measured motion"),
    ),
}


def training_score(r) -> float | None:
    """A method's median whole-run training error at its tuned values (the score its
    tuning chose them by: the last batch's, at the chosen value of that batch's knob)."""
    batches = r.get("tuning", {}).get("batches") or []
    if not batches:
        return None
    last = batches[-1]
    value = r["tuned"].get(last["knob"]) if last.get("knob") else next(iter(r["tuned"].values()))
    for v, score in zip(last["values"], last["scores"], strict=True):
        if value is not None and math.isclose(v, value, rel_tol=1e-9):
            return float(score)
    return None


def recommended(results: dict) -> tuple[str | None, dict]:
    """``(name, scores)``: the candidate with the lowest :func:`training_score` among
    those that ran (``None``: none), and every candidate's score."""
    scores = {n: training_score(results[n]) for n in CANDIDATES if n in results}
    known = {n: s for n, s in scores.items() if s is not None and math.isfinite(s)}
    return (min(known, key=known.get) if known else None), scores


def _command_rms(r, cond):
    effort = r["conditions"][cond]["tuned"].get("effort") or {}
    return effort.get("command_rms")


def worst(r, cond, label="tuned") -> float:
    """The largest last-window error over the held-out references (``inf``: one
    diverged): what the median does not show, a reference on which a rate runs away."""
    x = r["conditions"][cond][label]
    if any(x["diverged"]):
        return math.inf
    return float(max(x["last_window"]))


def verdict(results: dict, conditions, name: str | None = None) -> dict | None:
    """``{"method", "chosen_by", "conditions": {cond: ...}, "lowest_everywhere",
    "effort_within", "parts"}`` for method ``name`` (``None``: :func:`recommended`'s)
    among ``results`` (``None`` where it did not run)."""
    chosen, scores = recommended(results)
    name = chosen if name is None else name
    if name not in results:
        return None
    parts_of = PARTS.get(name, ())
    per, parts = {}, {}
    for cond in conditions:
        finals = {n: final(r, cond) for n, r in results.items()}
        best = min(finals, key=finals.get)
        mine = finals[name]
        efforts = {n: _command_rms(r, cond) for n, r in results.items() if n != "pd"}
        known = [v for v in efforts.values() if v is not None]
        low = min(known) if known else None
        ratio = efforts[name] / low if low and efforts[name] is not None else None
        worsts = {n: worst(r, cond) for n, r in results.items()}
        rival = min((n for n in worsts if n != name), key=worsts.get, default=None)
        per[cond] = {
            "worst": worsts[name],
            "lowest_worst": rival if rival and worsts[rival] < worsts[name] else name,
            "lowest_worst_error": min(worsts.values()),
            "is_lowest_worst": bool(rival is None or worsts[name] <= worsts[rival]),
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
            for part, peer, _ in parts_of
            if peer in finals
        }
    return {
        "method": name,
        "chosen_by": {
            "rule": "the lowest median whole-run training error at its tuned values among "
            + ", ".join(CANDIDATES),
            "training_scores": scores,
        },
        "conditions": per,
        "lowest_everywhere": all(x["is_lowest"] for x in per.values()),
        "lowest_worst_everywhere": all(x["is_lowest_worst"] for x in per.values()),
        "effort_within": all(x["effort_within"] for x in per.values()),
        "parts": parts,
    }


def lines(v: dict | None) -> list[str]:
    """The verdict as ``table.md``'s section (nothing where the method did not run)."""
    if v is None:
        return []
    name = v["method"]
    parts_of = PARTS.get(name, ())
    scores = ", ".join(
        f"{n} {s:.3f}" for n, s in v["chosen_by"]["training_scores"].items() if s is not None
    )
    out = [
        "",
        f"## The recommended method: {name}",
        "",
        f"Chosen by {v['chosen_by']['rule']} (training scores: {scores}): on the "
        "training references alone.",
        "",
        f"Lowest in every condition (median over the held-out references): "
        f"**{'yes' if v['lowest_everywhere'] else 'no'}**; on its worst held-out reference "
        f"too: **{'yes' if v['lowest_worst_everywhere'] else 'no'}**; effort "
        f"(command − reference RMS) within {100 * EFFORT_MARGIN:.0f} % of the lowest adaptive "
        f"row's in every condition: **{'yes' if v['effort_within'] else 'no'}**. Each part as "
        "the method without it, its error against the recommended one's (+50 %: 50 % "
        "higher without the part): "
        + "; ".join(f"{part}: {peer} ({what})" for part, peer, what in parts_of)
        + ".",
        "",
        "| condition | error (rad) | lowest | worst reference (rad) | lowest worst | "
        "effort ratio | " + " | ".join(f"without {p[0]} %" for p in parts_of) + " |",
        "|---|---|---|---|---|---|" + "---|" * len(parts_of),
    ]
    for cond, x in v["conditions"].items():
        lowest = "itself" if x["is_lowest"] else f"{x['lowest']} ({x['lowest_error']:.3f})"
        ratio = "" if x["effort_ratio"] is None else f"{x['effort_ratio']:.3f}"
        parts = [v["parts"][cond].get(p[0]) for p in parts_of]
        cells = " | ".join("" if d is None else f"{d:+.0f}" for d in parts)
        low_w = (
            "itself"
            if x["is_lowest_worst"]
            else f"{x['lowest_worst']} ({x['lowest_worst_error']:.3f})"
        )
        out.append(
            f"| {cond} | {x['error']:.3f} | {lowest} | {x['worst']:.3f} | {low_w} | {ratio} | "
            f"{cells} |"
        )
    return out
