"""Run ``nacjax sweep`` from a checkout: ``python scripts/sweep.py --grid grid.json ...``."""

import sys

from nacjax.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["sweep", *sys.argv[1:]]))
