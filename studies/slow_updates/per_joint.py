"""Where do baxter-exp2's slow updates hurt the paper's form: which joint, and when?

Systems I and II of ``baxter-exp2`` on the references where I ends worst (seeds 106 and
103), each joint's RMS tracking error (mrad) over 5 s stretches from 70 s to the end,
with the two updates (75 and 100 s) and what their acceptance test saw.

    python studies/slow_updates/per_joint.py > studies/slow_updates/records/DATE-DEVICE/per_joint.txt
"""

from __future__ import annotations

import datetime
import sys

import numpy as np

from nacjax import experiments as ex
from nacjax import progress

SEEDS = (106, 103)


def main() -> int:
    print(f"# {datetime.date.today()}: python studies/slow_updates/per_joint.py")
    for seed in SEEDS:
        cfg = ex.get_config("baxter-exp2", {"more_seeds": "[]", "reference.seed": seed})
        with progress.quiet():
            plant, t, e, _, systems, _, _ = ex.run_two_systems(cfg)
        t, e = np.asarray(t), [np.asarray(x) for x in e]
        ups = [
            f"{u['start_s']:g} s {'kept' if u['accepted'] else 'rejected'} "
            f"(held-out MSE {1e6 * u['mse_before']:.1f} -> {1e6 * u['mse_after']:.1f} µrad²)"
            for u in systems["I"]["updates"]
        ]
        print(f"seed {seed}; updates: " + "; ".join(ups))
        print("  joints: " + " ".join(plant.joint_names if hasattr(plant, "joint_names") else []))
        for a in range(70, round(t[-1]) + 1, 5):
            m = (t >= a) & (t < a + 5)
            if not m.any():
                continue
            rms = [" ".join(f"{1e3 * x:5.1f}" for x in np.sqrt(np.mean(ei[m] ** 2, 0))) for ei in e]
            print(f"  [{a:3d},{a + 5:3d}) s  I {rms[0]}   II {rms[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
