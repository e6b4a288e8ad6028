"""Run ``nacjax sweep`` from a checkout: ``python scripts/sweep.py --grid grid.json ...``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nacjax.cli import main  # noqa: E402

if __name__ == "__main__":
    raise SystemExit(main(["sweep", *sys.argv[1:]]))
