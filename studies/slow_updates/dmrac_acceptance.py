"""Which check turns away the DMRAC-style 1 s updates on the example servo arm?

``results/compare-servo-arm`` found the ``dmrac`` method (the paper's controller, its
regressor retrained every 1 s on a 5 s buffer) equal to the paper's controller to the
last digit in four conditions. This reruns its nominal condition at the committed
comparison's config and tuned rate (``law.P`` from ``parts/dmrac.json``) at the held-out
references, once as committed and once per variant of the acceptance rule, and counts
the updates each accepts, with the held-out error before and after.

    python studies/slow_updates/dmrac_acceptance.py --folder results/compare-servo-arm \\
        --out studies/slow_updates/records/DATE-DEVICE-dmrac-acceptance.json

Variants: ``as committed`` (``update.holdout=5``: a candidate must lower the error on
every fifth second of the buffer it did not train on), ``judged on the whole buffer``
(``update.holdout=0``: no worse on the buffer it trained on), and ``no prox``
(``update.prox=0``: the pull toward the pre-update weights off, holdout as committed),
and Adam's learning rate 10, 100 and 1000 times smaller than the committed 3e-4 (Adam
moves every weight by about the learning rate a step, whatever the error's size).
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

from nacjax import compare
from nacjax.experiments import get_config, with_overrides
from nacjax.scenario.fields import flatten
from nacjax.scenario.program import run_configs
from nacjax.storage import machine

VARIANTS = {
    "as committed": {},
    "judged on the whole buffer": {"update.holdout": 0},
    "no prox": {"update.prox": 0.0},
    "learning rate 3e-5": {"update.learning_rate": 3e-5},
    "learning rate 3e-6": {"update.learning_rate": 3e-6},
    "learning rate 3e-7": {"update.learning_rate": 3e-7},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--folder", type=Path, default=Path("results/compare-servo-arm"))
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per rollout")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    saved = json.loads((args.folder / "config.json").read_text())
    flat = flatten(saved["config"])
    held = [int(s) for s in flat.get("compare.heldout_seeds", (401, 402, 403, 404, 405))]
    flat = {k: v for k, v in flat.items() if not k.startswith("compare.")}
    rate = json.loads((args.folder / "parts" / "dmrac.json").read_text())["tuned"]
    config = get_config(saved["scenario"], {**flat, "run.duration_s": args.duration})
    # the nominal condition's configs exactly as the comparison makes them
    base, _ = compare.configs(config, compare.METHODS["dmrac"], [rate], ["nominal"], held)
    rows = []
    for name, fields in VARIANTS.items():
        configs = [with_overrides(c, fields) for c in base]
        t0 = time.perf_counter()
        _, _, logs, updates = run_configs(configs)
        info = jax.tree_util.tree_map(np.asarray, updates)
        taken = info.due.astype(bool)  # the blocks that ended with an update
        accepted = info.accepted & taken
        e = np.asarray(logs.e)  # (batch, ticks, n)
        last = e[:, -int(5.0 * config.run.control_hz) :]
        row = {
            "variant": name,
            "overrides": fields,
            "updates": int(taken.sum()),
            "accepted": int(accepted.sum()),
            "mse_before_median": float(np.median(info.mse_before[taken])),
            "mse_kept_median": float(np.median(info.mse_after[taken])),
            "samples_median": float(np.median(info.samples[taken])),
            "last_5s_frobenius": [float(np.linalg.norm(x)) for x in last],
            "wall_s": round(time.perf_counter() - t0, 1),
        }
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    record = {
        "date": datetime.date.today().isoformat(),
        "machine": machine(),
        "jax": jax.__version__,
        "command": "python " + " ".join(sys.argv),
        "folder": str(args.folder),
        "law.P": rate,
        "references": held,
        "rows": rows,
    }
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
