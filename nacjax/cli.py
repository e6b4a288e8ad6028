"""The ``nacjax`` command line (also ``python -m nacjax``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _demo(args) -> int:
    from nacjax.demo import run_demo

    metrics = run_demo(args.out)
    print(json.dumps(metrics, indent=1))
    print(f"figures and metrics in {args.out}/")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="nacjax", description="Neural adaptive tracking of flexible-joint robots."
    )
    sub = ap.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="pendulum Lyapunov check and Baxter PD tracking (about a minute on a CPU)"
    )
    demo.add_argument(
        "--out",
        type=Path,
        default=Path("results/demo"),
        help="output folder (default results/demo)",
    )
    demo.set_defaults(func=_demo)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"nacjax {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
