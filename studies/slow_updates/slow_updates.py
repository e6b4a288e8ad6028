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
from nacjax.feedforward import feedforward_error
from nacjax.metrics import window_frobenius
from nacjax.networks import NetworkParams

SEEDS = (202, 102, 103, 104, 105, 106)
VARIANTS = {"scenario": {}}


def measure(overrides: dict) -> dict:
    base = ex.get_config("baxter-exp2", {**overrides, "more_seeds": "[]"})
    rows = {}
    for online in (True, False):
        configs = [
            ex.with_overrides(base, {"reference.seed": s, "schedule.online_learning": online})
            for s in SEEDS
        ]
        plant, carry, logs, _ = ex.run_configs(configs)
        t = np.asarray(logs.t[0])
        e = np.asarray(logs.e)
        rows[online] = [
            window_frobenius(*base.samples(t, e[i]), [[100.0, 125.0]])[0] for i in range(len(SEEDS))
        ]
        if online:
            net, params0 = base.network_and_params(plant)
            final = NetworkParams(regressor=carry.learner.active, a=carry.fast.ctrl.a_hat)
            refs = [c.make_reference(plant) for c in configs]
            kw = dict(
                duration_s=25.0, rate_hz=100.0, start_s=100.0, payload_kg=base.plant.payload_kg
            )
            before = feedforward_error(plant, net, params0, refs, **kw)
            after = feedforward_error(plant, net, final, refs, per_reference=True, **kw)
    return {
        "overrides": overrides,
        "tracking_I": rows[True],
        "tracking_II": rows[False],
        "ff_before": before,
        "ff_after": after,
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
        "before the run and after its last update.",
        "",
        "| variant | I | II | ff error before | ff error after |",
        "|---|---|---|---|---|",
    ]
    for name, overrides in variants.items():
        r = measure(overrides)
        result["variants"][name] = r
        fb = 1e3 * np.mean(r["ff_before"]["error"], axis=1)
        fa = 1e3 * np.mean(r["ff_after"]["error"], axis=1)

        def cell(x, d=2):
            return f"{x[0]:.{d}f} / {np.median(x[1:]):.{d}f}"

        md.append(
            f"| {name} | {cell(r['tracking_I'])} | {cell(r['tracking_II'])} | "
            f"{cell(fb, 1)} | {cell(fa, 1)} |"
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
