"""``nacjax collect`` and ``nacjax train``: their flags and calls."""

from __future__ import annotations

import argparse
from pathlib import Path

from nacjax.cli import flags as F

_MODEL = "or any MJCF whose joints are driven by position actuators"
_EXCITATION = {
    "n_traj": "excitation trajectories (arms; default 30)",
    "n_samples": "samples per trajectory (2500 / 6000)",
}


def _excitation_flags(p) -> None:
    p.add_argument("--seed", type=int, help="excitation and training seed (default 0)")
    for name, text in _EXCITATION.items():
        p.add_argument(f"--{name.replace('_', '-')}", type=int, dest=name, help=text)


def collect_arguments(p) -> None:
    F.add_plant(p, _MODEL)
    F.add_out(p, "runs/data-PLANT")
    _excitation_flags(p)
    F.add_run_control(p, resume="continue an interrupted collection in --out")


def collect(args) -> int:
    from nacjax.training import collect_plant

    if (args.plant is None) == (args.model is None):
        raise ValueError("give exactly one of --plant or --model")
    out = args.out or Path("runs") / f"data-{args.plant or Path(args.model).stem}"
    _, ds = collect_plant(
        out,
        plant=args.plant,
        model=args.model,
        seed=args.seed or 0,
        n_traj=args.n_traj,
        n_samples=args.n_samples,
        resume=args.resume,
        progress=not args.no_progress,
        force=args.force,
    )
    print(f"{ds.q.shape[0]} trajectories x {ds.q.shape[1]} samples; saved to {out}/dataset.npz")
    return 0


def train_arguments(p) -> None:
    from nacjax.training import TrainConfig

    F.add_plant(p, _MODEL)
    F.add_out(p, "runs/train-PLANT")
    p.add_argument("--data", help="train on this dataset.npz instead of collecting")
    _excitation_flags(p)
    F.config_flags(
        p,
        TrainConfig,
        {
            "epochs": "--epochs",
            "learning_rate": "--learning-rate",
            "batch_size": "--batch-size",
            "l2": "--l2",
            "patience": "--patience",
        },
        defaults={
            "epochs": "default 100 for a shipped plant, 500 at most for a model of your own",
            "patience": "default 0 for a shipped plant, 10 for a model of your own",
        },
    )
    p.add_argument(
        "--recipe",
        choices=("paper", "until-stable"),
        help="start from a named recipe: the paper's 5 epochs, or until the validation "
        "error stops improving (default: a shipped plant's own, else until-stable)",
    )
    p.add_argument(
        "--position-feature",
        action=argparse.BooleanOptionalAction,
        dest="position_feature",
        help="make θ the first column of Y (the layers model only the dynamics part; "
        "default on for a model of your own, off for a shipped plant)",
    )
    p.add_argument(
        "--drop-self-contacts",
        action="store_true",
        help="leave out of training the recorded states in which the arm touches itself "
        "(the plant has no contact forces; the real arm cannot be there)",
    )
    F.add_run_control(p, resume="continue an interrupted run in --out")


def train(args) -> int:
    import dataclasses

    from nacjax.training import TrainConfig, train_plant
    from nacjax.training.recipe import RECIPES, default_train_config, plant_of_dataset

    if args.plant is not None and args.model is not None:
        raise ValueError("give one of --plant or --model, not both")
    if args.plant is None and args.model is None:
        if args.data is None:
            raise ValueError("give --plant or --model (or --data: the plant it was collected on)")
        args.plant, args.model = plant_of_dataset(args.data)
    name = args.plant or Path(args.model).stem
    base = RECIPES[args.recipe] if args.recipe else default_train_config(name)
    cfg = dataclasses.replace(base, **F.config_values(args, TrainConfig))
    feature = args.position_feature
    if feature is None:
        feature = args.plant is None  # a model of one's own: the spring's θ term given
    out = args.out or Path("runs") / f"train-{name}"
    report = train_plant(
        out,
        plant=args.plant,
        model=args.model,
        train_config=cfg,
        position_feature=feature,
        data=args.data,
        seed=cfg.seed,
        n_traj=args.n_traj,
        n_samples=args.n_samples,
        progress=not args.no_progress,
        resume=args.resume,
        force=args.force,
        drop_self_contacts=args.drop_self_contacts,
    )
    test = report["test"]
    per_joint = ", ".join(f"{x:.3f}" for x in test["normalised_error_per_joint"])
    print(f"test MSE {test['mse']:.3e}; normalised error per joint: {per_joint}")
    print(
        f"collection {report['collect_seconds']:.1f} s, training {report['train_seconds']:.1f} s; saved to {out}/"
    )
    return 0
