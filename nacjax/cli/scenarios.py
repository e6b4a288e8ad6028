"""``nacjax experiment``, ``sweep`` and ``tune``: the commands that run a scenario."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from nacjax.cli import flags as F


def _overrides(args) -> dict:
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


def _scenario_names(learning_only: bool = False) -> list[str]:
    from nacjax.scenario.registry import registered

    return sorted(n for n, r in registered().items() if r.config.slow_loop or not learning_only)


def _add_plugin(p) -> None:
    p.add_argument(
        "--plugin",
        action="append",
        metavar="MODULE",
        help="import this module first (repeatable): its registrations (a method, a "
        "condition: nacjax.compare.register_method, register_condition) take effect",
    )


def load_plugins(args) -> None:
    """Import each ``--plugin`` module; one that cannot be imported is a ValueError."""
    import importlib

    for name in getattr(args, "plugin", None) or ():
        try:
            importlib.import_module(name)
        except Exception as err:  # the module's own error, whatever it is, said in one line
            raise ValueError(
                f"--plugin {name}: cannot import it ({type(err).__name__}: {err})"
            ) from None


def experiment_arguments(p) -> None:
    p.add_argument("name", choices=_scenario_names())
    _add_plugin(p)
    F.add_out(p, "runs/NAME, or runs/MODEL-NAME with --model")
    F.add_scenario_inputs(p)
    p.add_argument(
        "--fields",
        action="store_true",
        help="print every config field (path = value; traced ones batch in a sweep) and exit",
    )
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    F.add_run_control(p, resume=RESUME, progress=False)


RESUME = "finish an interrupted run in --out, keeping the parts it saved (compare: its methods)"


def experiment(args) -> int:
    from nacjax.experiments import get_config, run_experiment

    load_plugins(args)
    if args.fields:
        from nacjax.scenario.fields import get, paths, traced_fields

        config = get_config(args.name, _overrides(args), args.model, args.network)
        traced = traced_fields(config)
        for p in paths(config):
            print(f"{p} = {get(config, p)!r}" + ("  (traced)" if p in traced else ""))
        return 0
    # an arm of one's own has its own default folder (runs/ARM-SCENARIO)
    default = f"{Path(args.model).stem}-{args.name}" if args.model else args.name
    out = args.out or Path("runs") / default
    result = run_experiment(
        args.name,
        out,
        _overrides(args),
        progress=not args.quiet,
        model=args.model,
        network=args.network,
        force=args.force,
        resume=args.resume,
    )
    print("\n".join(result.table))  # table.md less what follows on stderr, said once
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if result.diverged:
        print(f"warning: diverged: {', '.join(result.diverged)}", file=sys.stderr)
    print(f"results in {out}/")
    return 0


def compare_arguments(p) -> None:
    p.add_argument("--scenario", default="baxter-compare", help="default baxter-compare")
    p.add_argument("--methods", help="comma-separated methods (default: all; --list names them)")
    p.add_argument("--conditions", help="comma-separated conditions (default: all)")
    p.add_argument("--list", action="store_true", help="print the methods and conditions, exit")
    _add_plugin(p)
    F.add_out(p, "runs/SCENARIO")
    F.add_scenario_inputs(p, gains=False)
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    F.add_run_control(p, resume=RESUME, progress=False)


def compare(args) -> int:
    from nacjax import compare as cmp

    load_plugins(args)
    if args.list:
        for m in cmp.METHODS.values():
            print(f"method {m.name}: {m.about}" + (f" (tuned: {m.tuned})" if m.tuned else ""))
        for name, fields in cmp.CONDITIONS.items():
            print(f"condition {name}: {fields or 'the arm as modelled'}")
        for name, fields in cmp.UNSEEN.items():
            print(f"unseen condition {name} (held-out references only): {fields}")
        return 0
    for flag, field in ((args.methods, "compare.methods"), (args.conditions, "compare.conditions")):
        if flag:
            args.set = [*(args.set or []), f"{field}={flag}"]
    args.name, args.fields, args.gains, args.plugin = args.scenario, False, None, None
    return experiment(args)


def sweep_arguments(p) -> None:
    p.add_argument(
        "--scenario",
        default="baxter-exp2",
        choices=_scenario_names(learning_only=True),
        help="a scenario with online learning (default baxter-exp2)",
    )
    p.add_argument("--grid", required=True, help="JSON file: field name -> list of values")
    F.add_out(p, "runs/sweep-SCENARIO")
    p.add_argument(
        "--chunk",
        type=int,
        help="grid points per batch (default 64 per CPU device, 1024 per accelerator)",
    )
    F.add_scenario_inputs(p, gains=False)
    p.add_argument("--heatmap", nargs=2, metavar=("X", "Y"), help="grid axes of the heat map")
    p.add_argument("--distributed", action="store_true", help="run under jax.distributed")
    p.add_argument("--coordinator", help="coordinator address host:port (with --distributed)")
    p.add_argument("--num-processes", type=int, dest="num_processes")
    p.add_argument("--process-id", type=int, dest="process_id")
    F.add_run_control(p, resume="finish an interrupted sweep in --out")


def sweep(args) -> int:
    from nacjax.experiments import parse_set
    from nacjax.sweep import run_sweep

    dist = None
    if args.distributed:
        names = ("coordinator_address", "num_processes", "process_id")
        dist = dict(
            zip(names, (args.coordinator, args.num_processes, args.process_id), strict=True)
        )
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
        keys = ("n_points", "n_compilations", "n_diverged", "wall_s", "best")
        print(json.dumps({k: summary[k] for k in keys}, indent=1))
        print(f"results in {out}/")
    return 0


_TUNE_FLAGS = {
    "iterations": "--iterations",
    "learning_rate": "--lr",
    "n_train": "--train",
    "n_heldout": "--heldout",
    "mode": "--mode",
    "grad_check": "--grad-check",
    "truncate_s": "--truncate-s",
    "truncate_law_s": "--truncate-law-s",
}


def tune_arguments(p) -> None:
    from nacjax.tuning import TuneConfig
    from nacjax.tuning.loss import MODES

    p.add_argument("--scenario", required=True, choices=_scenario_names())
    p.add_argument("--params", nargs="+", required=True, metavar="FIELD", help="fields to tune")
    F.config_flags(p, TuneConfig, _TUNE_FLAGS, choices={"mode": MODES})
    F.add_out(p, "runs/tune-SCENARIO")
    F.add_scenario_inputs(p)
    F.add_run_control(p)


def tune(args) -> int:
    from nacjax.experiments import get_config
    from nacjax.tuning import TuneConfig, tune

    config = get_config(args.scenario, _overrides(args), args.model, args.network)
    out = args.out or Path("runs") / f"tune-{args.scenario}"
    config_ = TuneConfig(**F.config_values(args, TuneConfig))
    r = tune(config, args.params, out, config_, progress=not args.no_progress, force=args.force)
    keys = ("final", "train", "heldout", "heldout_improvement", "grad_check")
    print(json.dumps({k: r[k] for k in keys}, indent=1))
    print(
        f"results in {out}/ (run them: nacjax experiment {args.scenario} --gains {out}/tuned.json)"
    )
    return 0


_CLOSED_LOOP_FLAGS = {
    "iterations": "--iterations",
    "learning_rate": "--lr",
    "n_train": "--train",
    "n_heldout": "--heldout",
    "duration_s": "--duration-s",
    "truncate_s": "--truncate-s",
    "eval_every": "--eval-every",
    "patience": "--patience",
    "grad_check": "--grad-check",
    "gap": "--gap",
    "seed": "--seed",
    "loss": "--loss",
}


def closed_loop_arguments(p) -> None:
    from nacjax.training.closed_loop import LOSSES, ClosedLoopConfig

    p.add_argument(
        "--scenario",
        default="baxter-exp1",
        choices=_scenario_names(),
        help="the closed loop trained through (default baxter-exp1; its network is the start)",
    )
    F.config_flags(p, ClosedLoopConfig, _CLOSED_LOOP_FLAGS, choices={"loss": LOSSES})
    F.add_out(p, "runs/closed-loop-SCENARIO")
    F.add_scenario_inputs(p, gains=False)
    F.add_run_control(p, resume="continue an interrupted run in --out")


def closed_loop(args) -> int:
    from nacjax.experiments import get_config
    from nacjax.training.closed_loop import ClosedLoopConfig, train_closed_loop

    config = get_config(args.scenario, _overrides(args), args.model, args.network)
    out = args.out or Path("runs") / f"closed-loop-{args.scenario}"
    cl = ClosedLoopConfig(**F.config_values(args, ClosedLoopConfig))
    r = train_closed_loop(
        config, out, cl, progress=not args.no_progress, resume=args.resume, force=args.force
    )
    print(
        f"held-out error {r['heldout_start']:.4f} -> {r['heldout_best']:.4f} {r['heldout_unit']} "
        f"({100 * r['heldout_improvement']:.1f} % lower, iteration {r['best_iteration']})"
    )
    print(f"results in {out}/ (run them: nacjax experiment {args.scenario} --network {out})")
    return 0


def realtime_arguments(p) -> None:
    p.add_argument(
        "--scenario", default="baxter-exp2", choices=_scenario_names(), help="default baxter-exp2"
    )
    p.add_argument(
        "--rate", type=float, help="control rate, Hz (default: the scenario's run.control_hz)"
    )
    p.add_argument(
        "--systems", nargs="+", metavar="LABEL", help="run only these (I II, or PD adaptive)"
    )
    p.add_argument(
        "--robot",
        metavar="HOST:PORT",
        help="a robot already running (python -m nacjax.realtime.sim_robot, or a driver "
        "speaking nacjax.realtime.wire) in place of the simulated one; one system",
    )
    p.add_argument(
        "--spin",
        action="store_true",
        help="stay awake through the last 0.5 ms of each period and the state's arrival "
        "(polling): a warmer step where a core is free for it; on 2 cores it takes the "
        "robot's and the worker's time (docs/realtime.md)",
    )
    p.add_argument(
        "--step",
        choices=("auto", "native", "xla"),
        default="auto",
        help="the control step: compiled C++ (native; auto: where it runs, else XLA) or "
        "the jitted JAX step (xla)",
    )
    p.add_argument(
        "--priority",
        type=int,
        help="SCHED_FIFO priority of the loop and the simulated robot where the system "
        "allows it (default: nacjax.realtime.scheduling.PRIORITY, 50; 0: the default "
        "scheduler)",
    )
    F.add_out(p, "runs/realtime-SCENARIO")
    F.add_scenario_inputs(p)
    F.add_run_control(p)


def realtime(args) -> int:
    from nacjax.realtime import run_realtime, scheduling

    overrides = _overrides(args)
    if args.rate is not None:
        overrides["run.control_hz"] = args.rate
    robot = None
    if args.robot:
        host, _, port = args.robot.rpartition(":")
        if not port.isdigit():
            raise ValueError(f"--robot {args.robot}: give HOST:PORT")
        robot = (host or "127.0.0.1", int(port))
    if args.priority is not None and not 0 <= args.priority <= 99:
        raise ValueError(f"--priority {args.priority}: give 0 (none) to 99, SCHED_FIFO's range")
    out = args.out or Path("runs") / f"realtime-{args.scenario}"
    progress = not args.no_progress
    metrics = run_realtime(
        args.scenario,
        out,
        overrides,
        args.model,
        args.network,
        args.force,
        progress,
        args.systems,
        robot,
        spin=args.spin,
        step=args.step,
        priority=scheduling.PRIORITY if args.priority is None else args.priority,
    )
    print((out / "table.md").read_text())
    missed = sum(s["deadlines"]["missed"] for s in metrics["systems"].values())
    if missed:
        print(f"warning: the robot missed {missed} commands", file=sys.stderr)
    print(f"results in {out}/")
    return 0
