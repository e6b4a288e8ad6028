"""Train the networks shipped in ``assets/networks/`` with ``nacjax train``'s defaults.

    python scripts/train_shipped_networks.py [baxter] [baxter-rethink] [pendulum] [servo-arm]

Runs ``nacjax train --plant P --out results/train-P`` for each plant (``servo-arm``:
``--model assets/servo_arm.xml``, the example arm of one's own, with that case's
defaults) and copies the resulting ``network/`` checkpoint and ``report.json`` into
``assets/networks/P/`` (the data set itself is not shipped: it is large and the
command regenerates it from its seed).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = {"servo-arm": ["--model", "assets/servo_arm.xml"]}  # else --plant NAME


def main(argv: list[str]) -> int:
    for plant in argv or ["baxter", "pendulum"]:
        out = ROOT / "results" / f"train-{plant}"
        target = TARGET.get(plant, ["--plant", plant])
        subprocess.run(
            [sys.executable, "-m", "nacjax", "train", *target, "--out", str(out.relative_to(ROOT))],
            check=True,
            cwd=ROOT,
        )
        dest = ROOT / "assets" / "networks" / plant
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        shutil.copytree(out / "network", dest / "network")
        shutil.copy(out / "report.json", dest / "report.json")
        print(f"shipped {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
