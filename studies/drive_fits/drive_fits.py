"""Do the drives that fit the paper's PD column equally well predict the same adaptive
results? Runs ``baxter-exp1`` and ``baxter-exp2`` on each of Baxter's calibrated drives
(``plants.BAXTER_DRIVES``) with the scenario's defaults (the ``baxter-rethink`` network,
trained on ``rethink``), each into its own folder, and tabulates them side by side.

    python studies/drive_fits/drive_fits.py --out studies/drive_fits/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from nacjax import experiments as ex
from nacjax import plants


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drives", nargs="+", default=list(plants.BAXTER_DRIVES))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    rows1, rows2 = [], []
    for drive in args.drives:
        m1 = ex.run_experiment(
            "baxter-exp1",
            args.out / f"exp1-{drive}",
            {"plant.drive": drive},
            progress=False,
            force=True,
        ).metrics
        imp = m1["improvement_percent"]["l2"]
        spread = m1["more_seeds"]["l2_improvement_spread"]
        rows1.append(
            f"| {drive} | "
            + " | ".join(f"{x:.0f}" for x in [*imp, np.mean(imp)])
            + f" | {spread['median'][-1]:.0f} ({spread['min'][-1]:.0f}…{spread['max'][-1]:.0f}) |"
        )
        m2 = ex.run_experiment(
            "baxter-exp2",
            args.out / f"exp2-{drive}",
            {"plant.drive": drive},
            progress=False,
            force=True,
        ).metrics
        s, more = m2["systems"], m2["more_seeds"]
        cells = []
        for w in (3, 4):
            med = [np.median(np.array(more[k]["frobenius"])[:, w]) for k in ("I", "II")]
            cells.append(
                f"{s['I']['frobenius'][w]:.2f} / {s['II']['frobenius'][w]:.2f} "
                f"(median {med[0]:.2f} / {med[1]:.2f})"
            )
        rows2.append(f"| {drive} | " + " | ".join(cells) + " |")
    names = ("s0", "s1", "e0", "e1", "w0", "w1", "w2", "mean")
    md = [
        "# The adaptive controller on each calibrated drive",
        "",
        "`python studies/drive_fits/drive_fits.py " + " ".join(argv or sys.argv[1:]) + "`",
        "",
        "baxter-exp1, ℓ₂ improvement over PD, % (seed 101; last column: the mean's median"
        " (range) over seeds 102-106):",
        "",
        "| drive | " + " | ".join(names) + " | other seeds |",
        "|---|" + "---|" * 9,
        *rows1,
        "",
        "baxter-exp2, Frobenius norm, I / II (rad), seed 202 and the median over 102-106:",
        "",
        "| drive | [75,100] s | [100,125] s |",
        "|---|---|---|",
        *rows2,
    ]
    (args.out / "README.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
