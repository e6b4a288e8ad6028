"""Do baxter-exp2's slow updates make the network a better model of the arm?

For system I of ``baxter-exp2`` (online learning) on its reference (seed 202) and five
more (102-106), the network before the run and after its last update are compared with
the exact model told the 0.6 kg payload (:mod:`nacjax.networks.exact`), along each
reference over the last window, [100, 125] s: the feedforward error of
:mod:`nacjax.feedforward`, RMS per joint. Beside it the tracking error of that window,
for I and for II (no online learning). Each ``--variant`` is a set of field overrides of
the slow update (``NAME:FIELD=VALUE,FIELD=VALUE``).

    python studies/slow_updates/slow_updates.py --out studies/slow_updates/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import experiments as ex
from nacjax import progress
from nacjax.feedforward import feedforward_error

SEEDS = (202, 102, 103, 104, 105, 106)
VARIANTS = {"scenario": {}}


def measure(overrides: dict) -> dict:
    """Systems I and II on :data:`SEEDS` (``run_two_systems``, which also gives each
    system's final network against the payload-aware exact model over the last window),
    and the network before the run against the same model."""
    more = "[" + ",".join(str(s) for s in SEEDS[1:]) + "]"
    base = ex.get_config(
        "baxter-exp2", {**overrides, "reference.seed": SEEDS[0], "more_seeds": more}
    )
    with progress.quiet():
        plant, _, _, windows, systems, _, others = ex.run_two_systems(base)
    last = len(windows) - 1
    start, end = windows[last]
    net, params0 = base.network_and_params(plant)
    refs = [ex.with_overrides(base, {"reference.seed": s}).make_reference(plant) for s in SEEDS]
    before = feedforward_error(
        plant, net, params0, refs, end - start, 100.0, start, base.plant.payload_kg
    )

    def over_seeds(k, key):
        first = systems[k][key] if key == "frobenius" else systems[k]["feedforward"]["error"]
        rest = others[k][key] if key == "frobenius" else others[k]["feedforward_error"]
        return [first, *rest]

    return {
        "overrides": overrides,
        "window": [start, end],
        "tracking_I": [f[last] for f in over_seeds("I", "frobenius")],
        "tracking_II": [f[last] for f in over_seeds("II", "frobenius")],
        "ff_before": before,
        "ff_after": {"error": over_seeds("I", "feedforward")},
        "ff_after_II": {"error": over_seeds("II", "feedforward")},
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:FIELD=VALUE,...")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    variants = dict(VARIANTS)
    for v in args.variant:
        name, _, sets = v.partition(":")
        variants[name] = ex.parse_set(sets.split(",")) if sets else {}
    t0 = time.perf_counter()
    result = {
        "date": datetime.date.today().isoformat(),
        "command": "python studies/slow_updates/slow_updates.py " + " ".join(argv or sys.argv[1:]),
        "jax": jax.__version__,
        "seeds": list(SEEDS),
        "variants": {},
    }
    md = [
        f"# Slow updates against the exact model ({result['date']})",
        "",
        f"`{result['command']}`",
        "",
        "Last window [100,125] s of baxter-exp2, seed 202 and the median over 102-106:",
        "tracking Frobenius norm (rad) of I and II, and the network's feedforward error",
        "against the payload-aware exact model (mean over joints of the per-joint RMS, mrad)",
        "before the run and at its end (I: after its last update; II: its final â).",
        "",
        "| variant | I | II | ff error before | ff error after, I | after, II |",
        "|---|---|---|---|---|---|",
    ]
    for name, overrides in variants.items():
        r = measure(overrides)
        result["variants"][name] = r
        fb = 1e3 * np.mean(r["ff_before"]["error"], axis=1)
        fa = 1e3 * np.mean(r["ff_after"]["error"], axis=1)
        fa2 = 1e3 * np.mean(r["ff_after_II"]["error"], axis=1)

        def cell(x, d=2):
            return f"{x[0]:.{d}f} / {np.median(x[1:]):.{d}f}"

        md.append(
            f"| {name} | {cell(r['tracking_I'])} | {cell(r['tracking_II'])} | "
            f"{cell(fb, 1)} | {cell(fa, 1)} | {cell(fa2, 1)} |"
        )
        print(md[-1], flush=True)
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "slow_updates.json").write_text(json.dumps(result, indent=1))
    (args.out / "README.md").write_text("\n".join(md) + f"\n\n{result['wall_s']} s.\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
