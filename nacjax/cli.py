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


def _train(args) -> int:
    import dataclasses

    from nacjax.learning import NETWORK_DEFAULTS, TrainConfig, train_plant

    if (args.plant is None) == (args.model is None):
        raise ValueError("give exactly one of --plant or --model")
    name = args.plant or Path(args.model).stem
    base = NETWORK_DEFAULTS.get(name, TrainConfig())
    overrides = {
        k: getattr(args, k)
        for k in ("epochs", "learning_rate", "batch_size", "l2", "seed")
        if getattr(args, k) is not None
    }
    cfg = dataclasses.replace(base, **overrides)
    out = args.out or Path("results") / f"train-{name}"
    report = train_plant(
        out,
        plant=args.plant,
        model=args.model,
        train_config=cfg,
        data=args.data,
        seed=cfg.seed,
        n_traj=args.n_traj,
        n_samples=args.n_samples,
        progress=not args.no_progress,
    )
    test = report["test"]
    print(
        f"test MSE {test['mse']:.3e}; normalised error per joint: "
        + ", ".join(f"{x:.3f}" for x in test["normalised_error_per_joint"])
    )
    print(
        f"collection {report['collect_seconds']:.1f} s, training {report['train_seconds']:.1f} s; saved to {out}/"
    )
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

    tr = sub.add_parser(
        "train",
        help="collect excitation data and train the regressor network",
        description="Collect data by commanding excitation trajectories to the plant, "
        "train the network offline (Adam, MSE + L2), save a checkpoint.",
    )
    tr.add_argument("--plant", choices=["baxter", "pendulum"], help="a shipped plant")
    tr.add_argument("--model", help="or any MJCF whose joints are driven by position actuators")
    tr.add_argument("--out", type=Path, help="output folder (default results/train-PLANT)")
    tr.add_argument("--data", help="train on this dataset.npz instead of collecting")
    tr.add_argument("--epochs", type=int)
    tr.add_argument("--learning-rate", type=float, dest="learning_rate")
    tr.add_argument("--batch-size", type=int, dest="batch_size")
    tr.add_argument("--l2", type=float)
    tr.add_argument("--seed", type=int)
    tr.add_argument(
        "--n-traj", type=int, dest="n_traj", help="excitation trajectories (arms; default 30)"
    )
    tr.add_argument(
        "--n-samples", type=int, dest="n_samples", help="samples per trajectory (2500 / 6000)"
    )
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=_train)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (
        ValueError,
        FileNotFoundError,
    ) as err:  # includes ModelError, DatasetError, CheckpointError
        print(f"nacjax {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
