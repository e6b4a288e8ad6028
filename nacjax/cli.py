"""The ``nacjax`` command line (also ``python -m nacjax``)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from nacjax.stopping import stop_at_once


def _demo(args) -> int:
    from nacjax.demo import run_demo

    metrics = run_demo(args.out, force=args.force)
    print(json.dumps(metrics, indent=1))
    print(f"figures and metrics in {args.out}/")
    return 0


def _train(args) -> int:
    import dataclasses

    from nacjax.training import NETWORK_DEFAULTS, TrainConfig, train_plant
    from nacjax.training.recipe import plant_of_dataset

    if args.plant is not None and args.model is not None:
        raise ValueError("give one of --plant or --model, not both")
    if args.plant is None and args.model is None:
        if args.data is None:
            raise ValueError("give --plant or --model (or --data: the plant it was collected on)")
        args.plant, args.model = plant_of_dataset(args.data)
    name = args.plant or Path(args.model).stem
    base = NETWORK_DEFAULTS.get(name, TrainConfig())
    overrides = {
        k: getattr(args, k)
        for k in ("epochs", "learning_rate", "batch_size", "l2", "seed")
        if getattr(args, k) is not None
    }
    cfg = dataclasses.replace(base, **overrides)
    out = args.out or Path("runs") / f"train-{name}"
    report = train_plant(
        out,
        plant=args.plant,
        model=args.model,
        train_config=cfg,
        position_feature=args.position_feature,
        data=args.data,
        seed=cfg.seed,
        n_traj=args.n_traj,
        n_samples=args.n_samples,
        progress=not args.no_progress,
        resume=args.resume,
        force=args.force,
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


def _collect(args) -> int:
    from nacjax.training import collect_plant

    if (args.plant is None) == (args.model is None):
        raise ValueError("give exactly one of --plant or --model")
    name = args.plant or Path(args.model).stem
    out = args.out or Path("runs") / f"data-{name}"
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


def _gains_and_sets(args) -> dict:
    """``--gains FILE`` (a ``nacjax tune`` output: field path -> value), then ``--set``."""
    from nacjax.experiments import parse_set

    overrides = {}
    if getattr(args, "gains", None):
        try:
            overrides = json.loads(Path(args.gains).read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"--gains {args.gains}: cannot read it ({err})") from None
        if not isinstance(overrides, dict):
            raise ValueError(f"--gains {args.gains}: expected a JSON object of field -> value")
    return {**overrides, **parse_set(args.set)}


def _experiment(args) -> int:
    from nacjax.experiments import get_config, run_experiment

    if args.fields:
        from nacjax.experiments.fields import get, paths, traced_fields

        config = get_config(args.name, _gains_and_sets(args), args.model, args.network)
        traced = traced_fields(config)
        for p in paths(config):
            print(f"{p} = {get(config, p)!r}" + ("  (traced)" if p in traced else ""))
        return 0
    out = args.out or Path("runs") / args.name
    metrics = run_experiment(
        args.name,
        out,
        _gains_and_sets(args),
        progress=not args.quiet,
        model=args.model,
        network=args.network,
        force=args.force,
    )
    print((out / "table.md").read_text())
    for w in metrics.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    bad = [
        k
        for k, v in {**metrics.get("systems", {}), **metrics.get("controllers", {})}.items()
        if v.get("diverged")
    ] + ([args.name] if metrics.get("diverged") else [])
    if bad:
        print(f"warning: diverged: {', '.join(bad)}", file=sys.stderr)
    print(f"results in {out}/")
    return 0


def _sweep(args) -> int:
    from nacjax.experiments import parse_set
    from nacjax.sweep import run_sweep

    dist = None
    if args.distributed:
        dist = {
            "coordinator_address": args.coordinator,
            "num_processes": args.num_processes,
            "process_id": args.process_id,
        }
    out = args.out or Path("runs") / f"sweep-{args.scenario}"
    summary = run_sweep(
        args.scenario,
        args.grid,
        out,
        chunk=args.chunk,
        base_overrides=parse_set(args.set),
        resume=args.resume,
        progress=not args.no_progress,
        distributed=dist,
        heatmap=tuple(args.heatmap) if args.heatmap else None,
        model=args.model,
        network=args.network,
        force=args.force,
    )
    if summary:
        print(
            json.dumps(
                {
                    k: summary[k]
                    for k in ("n_points", "n_compilations", "n_diverged", "wall_s", "best")
                },
                indent=1,
            )
        )
        print(f"results in {out}/")
    return 0


def _tune(args) -> int:
    from nacjax.experiments import get_config
    from nacjax.tuning import TuneConfig, tune

    config = get_config(args.scenario, _gains_and_sets(args), args.model, args.network)
    fields = {
        k: getattr(args, k)
        for k in (
            "iterations",
            "learning_rate",
            "n_train",
            "n_heldout",
            "mode",
            "grad_check",
            "truncate_s",
            "truncate_law_s",
        )
        if getattr(args, k) is not None
    }
    out = args.out or Path("runs") / f"tune-{args.scenario}"
    r = tune(
        config,
        args.params,
        out,
        TuneConfig(**fields),
        progress=not args.no_progress,
        force=args.force,
    )
    print(
        json.dumps(
            {k: r[k] for k in ("final", "train", "heldout", "heldout_improvement", "grad_check")},
            indent=1,
        )
    )
    print(
        f"results in {out}/ (run them: nacjax experiment {args.scenario} --gains {out}/tuned.json)"
    )
    return 0


def _identify(args) -> int:
    from nacjax.identification import IdentifyConfig, identify, load_log, plant_for_log

    log = load_log(args.data)
    plant = plant_for_log(log, args.plant, args.model)
    fields = {
        k: getattr(args, k)
        for k in ("iterations", "segment_s", "velocity_weight")
        if getattr(args, k) is not None
    }
    name = args.plant or Path(args.model).stem
    out = args.out or Path("runs") / f"identify-{name}"
    r = identify(
        log,
        plant,
        args.params,
        out,
        IdentifyConfig(**fields),
        progress=not args.no_progress,
        force=args.force,
        source=str(args.data),
    )
    print(json.dumps({k: r[k] for k in ("final", "fit")}, indent=1))
    print(f"results in {out}/ (identified.json, report.json, fit.png)")
    return 0


def _bench(args) -> int:
    from nacjax.bench import run_bench

    r = run_bench(
        args.out,
        batches=args.batches,
        repeats=args.repeats,
        baseline_batch=args.baseline_batch,
        quick=args.quick,
        sections=args.sections,
        physics=args.physics,
    )
    from nacjax.bench.report import markdown

    print(markdown(r))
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
        default=Path("runs/demo"),
        help="output folder (default runs/demo)",
    )
    _force_argument(demo)
    demo.set_defaults(func=_demo)

    tr = sub.add_parser(
        "train",
        help="collect excitation data and train the regressor network",
        description="Collect data by commanding excitation trajectories to the plant, "
        "train the network offline (Adam, MSE + L2), save a checkpoint.",
    )
    tr.add_argument(
        "--plant", choices=["baxter", "baxter-rethink", "pendulum"], help="a shipped plant"
    )
    tr.add_argument("--model", help="or any MJCF whose joints are driven by position actuators")
    tr.add_argument("--out", type=Path, help="output folder (default runs/train-PLANT)")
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
    tr.add_argument(
        "--position-feature",
        action="store_true",
        dest="position_feature",
        help="make θ the first column of Y (the layers model only the dynamics part)",
    )
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    _force_argument(tr)
    tr.set_defaults(func=_train)

    co = sub.add_parser(
        "collect",
        help="collect excitation data only (train on it later with train --data)",
        description="Command excitation trajectories to the plant and save "
        "dataset.npz; chunks of trajectories are saved as they finish, so --resume "
        "continues an interrupted collection.",
    )
    co.add_argument(
        "--plant", choices=["baxter", "baxter-rethink", "pendulum"], help="a shipped plant"
    )
    co.add_argument("--model", help="or any MJCF whose joints are driven by position actuators")
    co.add_argument("--out", type=Path, help="output folder (default runs/data-PLANT)")
    co.add_argument("--seed", type=int)
    co.add_argument("--n-traj", type=int, dest="n_traj", help="excitation trajectories")
    co.add_argument("--n-samples", type=int, dest="n_samples", help="samples per trajectory")
    co.add_argument("--no-progress", action="store_true", help="no progress bar")
    co.add_argument(
        "--resume", action="store_true", help="continue an interrupted collection in --out"
    )
    _force_argument(co)
    co.set_defaults(func=_collect)

    from nacjax.experiments.registry import SCENARIOS

    ex = sub.add_parser(
        "experiment",
        help="run one of the paper's scenarios",
        description="Run a paper scenario (the paper's values as defaults; config.json "
        "lists where they differ and why) and write config.json, metrics.json, table.md "
        "and figures.",
    )
    ex.add_argument("name", choices=sorted(SCENARIOS))
    ex.add_argument("--out", type=Path, help="output folder (default runs/NAME)")
    ex.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override a config field (repeatable) by its path, e.g. --set "
        "run.duration_s=30, or by its name where one section has it (--set duration_s=30)",
    )
    _model_arguments(ex)
    _gains_argument(ex)
    ex.add_argument(
        "--fields",
        action="store_true",
        help="print every config field (path = value; traced ones batch in a sweep) and exit",
    )
    ex.add_argument("--quiet", action="store_true", help="no progress messages")
    _force_argument(ex)
    ex.set_defaults(func=_experiment)

    sw = sub.add_parser(
        "sweep",
        help="run a grid over a scenario's fields as one compiled program",
        description="Run the product grid of GRID.json (field name -> list of values) over "
        "a scenario, batched under vmap and sharded over every local device; writes "
        "results.csv, results.json, summary.json and figures.",
    )
    sw.add_argument(
        "--scenario",
        default="baxter-exp2",
        choices=sorted(n for n, c in SCENARIOS.items() if c.learning),
        help="a scenario with online learning (default baxter-exp2)",
    )
    sw.add_argument("--grid", required=True, help="JSON file: field name -> list of values")
    sw.add_argument("--out", type=Path, help="output folder (default runs/sweep-SCENARIO)")
    sw.add_argument("--chunk", type=int, default=64, help="grid points per batch (default 64)")
    sw.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override a base config field (path or name, as for nacjax experiment)",
    )
    _model_arguments(sw)
    sw.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    sw.add_argument("--heatmap", nargs=2, metavar=("X", "Y"), help="grid axes of the heat map")
    sw.add_argument("--no-progress", action="store_true")
    sw.add_argument("--distributed", action="store_true", help="run under jax.distributed")
    sw.add_argument("--coordinator", help="coordinator address host:port (with --distributed)")
    sw.add_argument("--num-processes", type=int, dest="num_processes")
    sw.add_argument("--process-id", type=int, dest="process_id")
    _force_argument(sw)
    sw.set_defaults(func=_sweep)

    from nacjax.tuning import TUNABLE

    tu = sub.add_parser(
        "tune",
        help="fit a scenario's gains by gradient descent through the closed loop",
        description="Adam on log(values) of the fields named, minimising the mean Frobenius "
        "norm of the tracking error over training trajectories (reference, noise and payload "
        "seeds); held-out trajectories measure the result. Writes tuned.json (use it with "
        "nacjax experiment --gains), report.json and loss.png. Tunable: " + ", ".join(TUNABLE),
    )
    tu.add_argument("--scenario", required=True, choices=sorted(SCENARIOS))
    tu.add_argument("--params", nargs="+", required=True, metavar="FIELD", help="fields to tune")
    tu.add_argument("--iterations", type=int, help="gradient steps (default 20)")
    tu.add_argument(
        "--lr", type=float, dest="learning_rate", help="Adam step on log(value) (default 0.1)"
    )
    tu.add_argument("--train", type=int, dest="n_train", help="training trajectories (default 4)")
    tu.add_argument(
        "--heldout", type=int, dest="n_heldout", help="held-out trajectories (default 4)"
    )
    tu.add_argument(
        "--mode", choices=("forward", "reverse"), help="differentiation mode (default forward)"
    )
    tu.add_argument(
        "--grad-check",
        type=int,
        dest="grad_check",
        help="finite-difference directions checked at the start (default 3; 0: none)",
    )
    tu.add_argument(
        "--truncate-s",
        type=float,
        dest="truncate_s",
        help="cut the state's derivatives every this many s (default 0: the exact gradient)",
    )
    tu.add_argument(
        "--truncate-law-s",
        type=float,
        dest="truncate_law_s",
        help="cut the derivatives of â every this many s instead (default: with the "
        "state's; 0: never)",
    )
    tu.add_argument("--out", type=Path, help="output folder (default runs/tune-SCENARIO)")
    tu.add_argument("--set", action="append", metavar="FIELD=VALUE", help="override a config field")
    _model_arguments(tu)
    _gains_argument(tu)
    tu.add_argument("--no-progress", action="store_true")
    _force_argument(tu)
    tu.set_defaults(func=_tune)

    from nacjax.identification import PARAMS

    ide = sub.add_parser(
        "identify",
        help="fit plant parameters to a logged run by gradients through the plant",
        description="Levenberg-Marquardt on the plant parameters named (and each segment's "
        "initial state), matching simulated segments of the log to the measured joints. "
        "LOG.npz holds t (T,), theta_m (T, n) (held from t[k] to t[k+1]), q (T, n) and "
        "optionally qd (T, n). Writes identified.json (absolute values, SI units), "
        "report.json and fit.png. Parameters: " + ", ".join(PARAMS),
    )
    ide.add_argument(
        "--plant", choices=["baxter", "baxter-rethink", "pendulum"], help="a shipped plant"
    )
    ide.add_argument("--model", type=Path, help="an MJCF file of your own")
    ide.add_argument("--data", type=Path, required=True, metavar="LOG.npz", help="the log")
    ide.add_argument("--params", nargs="+", required=True, metavar="NAME", choices=sorted(PARAMS))
    ide.add_argument("--iterations", type=int, help="Levenberg-Marquardt steps (default 30)")
    ide.add_argument(
        "--segment-s", type=float, dest="segment_s", help="simulated segment length (default 0.2 s)"
    )
    ide.add_argument(
        "--velocity-weight",
        type=float,
        dest="velocity_weight",
        help="rad of position error per rad/s of velocity error (default 0.1)",
    )
    ide.add_argument("--out", type=Path, help="output folder (default runs/identify-NAME)")
    ide.add_argument("--no-progress", action="store_true")
    _force_argument(ide)
    ide.set_defaults(func=_identify)

    be = sub.add_parser(
        "bench",
        help="throughput, latency and scaling against MuJoCo C + NumPy on this machine",
        description="Time the baxter-exp2 program (events x1/5) at several batch sizes, the "
        "MuJoCo C + NumPy baselines, one slow update, offline training per epoch, the "
        "FLOP/byte floor and scaling; writes OUT/<date>-<device>-bench.{json,md,png}.",
    )
    be.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    be.add_argument(
        "--batches",
        type=int,
        nargs="+",
        help="default: 1 16 (CPU), 1 16 256 4096 16384 (GPU); with --quick 1 (CPU), 1 256 (GPU)",
    )
    be.add_argument("--repeats", type=int, default=3)
    be.add_argument(
        "--baseline-batch",
        type=int,
        dest="baseline_batch",
        help="threaded baseline batch (default 4 x cores)",
    )
    be.add_argument(
        "--quick",
        action="store_true",
        help="5 s rollouts, one batch size, no other controllers, floor or scaling tables",
    )
    be.add_argument(
        "--sections",
        nargs="+",
        help="run only these: rollouts baselines slow_update floor ceilings rollouts_other "
        "training scaling",
    )
    be.add_argument(
        "--physics",
        nargs="+",
        choices=("mjx", "c"),
        help="the rollouts' physics paths (default: c mjx on a CPU, mjx on a GPU)",
    )
    be.set_defaults(func=_bench)
    return ap


def _force_argument(parser) -> None:
    parser.add_argument(
        "--force", action="store_true", help="replace a finished run in --out (refused without)"
    )


def _gains_argument(parser) -> None:
    parser.add_argument(
        "--gains",
        metavar="FILE",
        help="field values from a JSON file (tuned.json of nacjax tune); --set wins over it",
    )


def _model_arguments(parser) -> None:
    parser.add_argument(
        "--model",
        metavar="PATH",
        help="an MJCF of your own (position actuators on hinge joints) in place of the "
        "scenario's arm; runs on the ideal drive (eq. 1)",
    )
    parser.add_argument(
        "--network",
        metavar="PATH",
        help="the regressor network: the --out folder of nacjax train (or its network/)",
    )


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), "")
    resumable = command in ("collect", "train", "sweep")
    again = " Run the same command with --resume to continue." if resumable else ""

    def stopped(signum) -> str:
        what = "terminated" if signum == signal.SIGTERM else "interrupted"
        return f"nacjax {command}: {what}; what finished is saved.{again}"

    # from the first moment: building the parser already imports JAX
    with stop_at_once(stopped):
        args = build_parser().parse_args(argv)
        try:
            return args.func(args)
        except (
            ValueError,
            FileNotFoundError,
        ) as err:  # includes ModelError, DatasetError, CheckpointError, ConfigError, SweepError
            print(f"nacjax {args.command}: error: {err}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:  # outside the main thread, where signals stay Python's
            print(stopped(signal.SIGINT), file=sys.stderr)
            return 130


if __name__ == "__main__":
    raise SystemExit(main())
