"""The subcommands: each a :class:`Command` with its flags and the call it makes. The
work is in the library; these read the flags, call it, and print what it returns."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from nacjax.cli import scenarios, tools, training


class Command(NamedTuple):
    name: str
    help: str
    description: str
    arguments: Callable  # (parser) -> None
    run: Callable  # (args) -> exit code


def commands() -> list[Command]:
    """Every subcommand, in the order ``nacjax --help`` lists them."""
    return [*_first_steps(), *_scenario_runs(), *_fits(), *_tools()]


def _first_steps() -> list[Command]:
    """The demo, and a network of one's own: data, training."""
    return [
        Command(
            "demo",
            "pendulum Lyapunov check and Baxter PD tracking (about a minute on a CPU)",
            None,
            tools.demo_arguments,
            tools.demo,
        ),
        Command(
            "train",
            "collect excitation data and train the regressor network",
            "Collect data by commanding excitation trajectories to the plant, train the network "
            "offline (Adam, MSE + L2), save a checkpoint.",
            training.train_arguments,
            training.train,
        ),
        Command(
            "collect",
            "collect excitation data only (train on it later with train --data)",
            "Command excitation trajectories to the plant and save dataset.npz; chunks of "
            "trajectories are saved as they finish, so --resume continues an interrupted collection.",
            training.collect_arguments,
            training.collect,
        ),
    ]


def _scenario_runs() -> list[Command]:
    """A scenario run: once, over a grid, beside its peers, on the wall clock."""
    return [
        Command(
            "experiment",
            "run one of the paper's scenarios",
            "Run a paper scenario (the paper's values as defaults; config.json lists where they "
            "differ and why) and write config.json, metrics.json, table.md and figures.",
            scenarios.experiment_arguments,
            scenarios.experiment,
        ),
        Command(
            "sweep",
            "run a grid over a scenario's fields as one compiled program",
            "Run the product grid of GRID.json (field name -> list of values) over a scenario, "
            "batched under vmap and sharded over every local device; writes results.csv, "
            "results.json, summary.json and figures.",
            scenarios.sweep_arguments,
            scenarios.sweep,
        ),
        Command(
            "compare",
            "the paper's controller beside its peers over conditions and references",
            "Run every method (the paper's controller in its forms, Slotine-Li, Neural-Fly, "
            "DMRAC-style retraining, the exact model, PD) over every condition (payloads, "
            "friction, springs, a reality gap) on training and held-out references, each "
            "method's rate on the same grid, one compiled program per method; writes "
            "table.md, metrics.json and a figure per condition. --list names them.",
            scenarios.compare_arguments,
            scenarios.compare,
        ),
        Command(
            "realtime",
            "run a scenario's protocol against a simulated robot on the wall clock",
            "The control loop at the scenario's rate on absolute deadlines, against a simulated "
            "robot (MuJoCo C in its own process, UDP on loopback, a 0.2 s watchdog), the slow "
            "updates in a background process and swapped in between ticks; each system beside "
            "the same run offline. Writes table.md, metrics.json (with the deadline "
            "statistics), tracking_error.png, latency.png and the logs.",
            scenarios.realtime_arguments,
            scenarios.realtime,
        ),
    ]


def _fits() -> list[Command]:
    """Gradients through the closed loop or the plant: gains, the regressor, plant parameters."""
    from nacjax.identification import PARAMS
    from nacjax.tuning import TUNABLE

    return [
        Command(
            "tune",
            "fit a scenario's gains by gradient descent through the closed loop",
            "Adam on log(values) of the fields named, minimising the mean Frobenius norm of the "
            "tracking error over training trajectories (reference, noise and payload seeds); "
            "held-out trajectories measure the result. Writes tuned.json (use it with nacjax "
            "experiment --gains), report.json and loss.png. Tunable: " + ", ".join(TUNABLE),
            scenarios.tune_arguments,
            scenarios.tune,
        ),
        Command(
            "train-closed-loop",
            "train the regressor through the closed loop, for tracking",
            "From the scenario's network, Adam on the regressor's weights minimising the mean "
            "Frobenius norm of the tracking error of short closed-loop rollouts (the "
            "adaptation law running) over an ensemble of references, payloads, friction, "
            "spring stiffness and reality-gap draws; held-out rollouts keep the best weights "
            "and stop the run. Writes network/ (use it with --network), report.json and loss.png.",
            scenarios.closed_loop_arguments,
            scenarios.closed_loop,
        ),
        Command(
            "identify",
            "fit plant parameters to a logged run by gradients through the plant",
            "Levenberg-Marquardt on the plant parameters named (and each segment's initial "
            "state), matching simulated segments of the log to the measured joints. LOG.npz "
            "holds t (T,), theta_m (T, n) (held from t[k] to t[k+1]), q (T, n) and optionally "
            "qd (T, n). Writes identified.json (absolute values, SI units), report.json and "
            "fit.png. Parameters: " + ", ".join(PARAMS),
            tools.identify_arguments,
            tools.identify,
        ),
    ]


def _tools() -> list[Command]:
    """Measuring this machine."""
    return [
        Command(
            "bench",
            "throughput, latency and scaling against MuJoCo C + NumPy on this machine",
            "Time the baxter-exp2 program (events x1/5) at several batch sizes, the MuJoCo C + "
            "NumPy baselines, one slow update, offline training per epoch, the FLOP/byte floor "
            "and scaling; writes OUT/<date>-<device>-bench.{json,md,png}.",
            tools.bench_arguments,
            tools.bench,
        ),
    ]
