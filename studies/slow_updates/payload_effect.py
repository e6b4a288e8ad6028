"""How much does baxter-exp2's payload change the command the arm needs?

The exact model without the payload against the exact model told the 0.6 kg payload,
along baxter-exp2's reference (seed 202) and five more, over the last window
[100, 125] s: the feedforward error (:mod:`nacjax.feedforward`) of the nominal model.
This is all that online learning could gain from the payload, beside the network's own
error (5-6 mrad RMS, ``records/``).

    python studies/slow_updates/payload_effect.py > studies/slow_updates/records/DATE-DEVICE/payload_effect.txt
"""

from __future__ import annotations

import datetime
import sys

import numpy as np

from nacjax import experiments as ex
from nacjax import networks
from nacjax.feedforward import feedforward_error

SEEDS = (202, 102, 103, 104, 105, 106)


def main():
    cfg = ex.get_config("baxter-exp2")
    plant = cfg.make_plant()
    refs = [ex.with_overrides(cfg, {"reference.seed": s}).make_reference(plant) for s in SEEDS]
    nominal, params = networks.exact_model(plant)
    ff = feedforward_error(
        plant, nominal, params, refs, 25.0, 100.0, start_s=100.0, payload_kg=cfg.plant.payload_kg
    )
    print(f"# {datetime.date.today()}: python studies/slow_updates/payload_effect.py")
    print(f"seeds {list(SEEDS)}, window [100,125] s, payload {cfg.plant.payload_kg} kg")
    print("nominal exact model against the payload-aware one, RMS per joint (mrad):")
    for s, err, need in zip(SEEDS, ff["error"], ff["needed"], strict=True):
        print(
            f"  seed {s}: "
            + " ".join(f"{1e3 * x:.2f}" for x in err)
            + f"  (mean {1e3 * np.mean(err):.2f}; the needed correction's mean {1e3 * np.mean(need):.1f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
