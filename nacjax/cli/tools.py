"""``nacjax demo``, ``identify`` and ``bench``."""

from __future__ import annotations

import json
from pathlib import Path

from nacjax.cli import flags as F


def demo_arguments(p) -> None:
    p.add_argument(
        "--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)"
    )
    F.add_run_control(p, progress=False)


def demo(args) -> int:
    from nacjax.demo import run_demo

    metrics = run_demo(args.out, force=args.force)
    print(json.dumps(metrics, indent=1))
    print(f"figures and metrics in {args.out}/")
    return 0


def identify_arguments(p) -> None:
    from nacjax.identification import PARAMS, IdentifyConfig
    from nacjax.plants import PLANTS

    p.add_argument("--plant", choices=sorted(PLANTS), help="a shipped plant")
    p.add_argument("--model", type=Path, help="an MJCF file of your own")
    p.add_argument("--data", type=Path, required=True, metavar="LOG.npz", help="the log")
    p.add_argument("--params", nargs="+", required=True, metavar="NAME", choices=sorted(PARAMS))
    flags = {
        "iterations": "--iterations",
        "segment_s": "--segment-s",
        "velocity_weight": "--velocity-weight",
    }
    F.config_flags(p, IdentifyConfig, flags)
    F.add_out(p, "runs/identify-NAME")
    F.add_run_control(p)


def identify(args) -> int:
    from nacjax.identification import IdentifyConfig, identify, load_log, plant_for_log

    log = load_log(args.data)
    plant = plant_for_log(log, args.plant, args.model)
    out = args.out or Path("runs") / f"identify-{args.plant or Path(args.model).stem}"
    config = IdentifyConfig(**F.config_values(args, IdentifyConfig))
    progress = not args.no_progress
    r = identify(log, plant, args.params, out, config, progress, args.force, str(args.data))
    print(json.dumps({k: r[k] for k in ("final", "fit")}, indent=1))
    print(f"results in {out}/ (identified.json, report.json, fit.png)")
    return 0


def bench_arguments(p) -> None:
    p.add_argument(
        "--out", type=Path, default=Path("runs/bench"), help="output folder (default runs/bench)"
    )
    p.add_argument(
        "--batches",
        type=int,
        nargs="+",
        help="default: 1 16 (CPU), 1 16 256 4096 16384 (GPU); with --quick 1 (CPU), 1 256 (GPU)",
    )
    p.add_argument("--repeats", type=int, default=3, help="timed calls per case (default 3)")
    p.add_argument(
        "--baseline-batch",
        type=int,
        dest="baseline_batch",
        help="threaded baseline batch (default 4 x cores)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="5 s rollouts, one batch size, no other controllers, floor or scaling tables",
    )
    p.add_argument(
        "--sections",
        nargs="+",
        help="run only these: rollouts baselines slow_update floor ceilings rollouts_other training scaling",
    )
    p.add_argument(
        "--physics",
        nargs="+",
        choices=("mjx", "c"),
        help="the rollouts' physics paths (default: c mjx on a CPU, mjx on a GPU)",
    )


def bench(args) -> int:
    from nacjax.bench import run_bench
    from nacjax.bench.report import markdown

    keys = ("batches", "repeats", "baseline_batch", "quick", "sections", "physics")
    print(markdown(run_bench(args.out, **{k: getattr(args, k) for k in keys})))
    return 0
