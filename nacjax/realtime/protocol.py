"""``nacjax realtime``: a scenario's protocol on the simulated robot, on the wall clock.

Each system of the protocol (I and II where the scenario learns online, else PD and
the adaptive controller) runs in turn: the robot (:mod:`~nacjax.realtime.sim_robot`) in
its own process, the slow updates in theirs (:mod:`~nacjax.realtime.worker`), the
control loop (:mod:`~nacjax.realtime.runner`) here. Then the same system runs offline
(the compiled program of ``nacjax experiment``), and the report sets the two beside each
other: the tracking error per window, the largest difference of the error, and the
deadline statistics (read-to-write latency, lateness of the state's arrival against the
tick's start, commands the robot missed), apart for the ticks with a slow update
running. Writes ``metrics.json``, ``table.md``, ``tracking_error.png``, ``latency.png``
and each system's logs (``controller-*.log``, ``robot-*.log``).
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from nacjax import runs
from nacjax.metrics import per_joint_norms, window_frobenius
from nacjax.realtime import runner, scheduling, sim_robot, wire
from nacjax.realtime.logfile import read_log
from nacjax.realtime.worker import SlowWorker
from nacjax.scenario.fields import config_dict, with_overrides
from nacjax.scenario.run import get_config

MIN_LATENCY_S = 0.5  # the slow update's latency on the clock, where the scenario's is less


def systems_of(config) -> dict[str, dict]:
    """The protocol's systems: label -> the overrides that make it."""
    if config.slow_loop:
        return {"I": {"schedule.online_learning": True}, "II": {"schedule.online_learning": False}}
    return {"PD": {"controller.kind": "pd"}, "adaptive": {"controller.kind": "adaptive"}}


def _robot(config, log, priority):
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    spec = sim_robot.robot_spec(config, log, priority=priority)
    proc = ctx.Process(target=sim_robot.serve, args=(spec, 0, child), daemon=True)
    proc.start()
    deadline = time.monotonic() + 600
    while not parent.poll(0.2):
        if not proc.is_alive() or time.monotonic() > deadline:
            raise RuntimeError(f"the simulated robot did not start (exit code {proc.exitcode})")
    return proc, parent.recv()


def run_system(
    config,
    out: Path,
    label: str,
    say,
    address=None,
    spin=False,
    step="auto",
    priority=scheduling.PRIORITY,
) -> dict:
    """One system (``config``, resolved) against a fresh simulated robot (or the robot at ``address``, a
    ``(host, port)`` speaking :mod:`~nacjax.realtime.wire`); its logs in ``out``.
    ``spin``: the loop stays awake through the end of each period and the state's
    arrival (:data:`~nacjax.realtime.runner.SPIN_S`); else it sleeps. ``step``: the
    control step's backend (:class:`~nacjax.realtime.runner.ControlLoop`); ``priority``:
    the loop's and the simulated robot's ``SCHED_FIFO`` priority (0: none;
    :mod:`~nacjax.realtime.scheduling`)."""
    n = config.make_plant().n_joints
    say(f"{label}: starting the robot and compiling …")
    proc = None
    if address is None:
        log = out / f"robot-{label}.log"
        proc, port = _robot(config, log, priority)
        address = ("127.0.0.1", port)
    learning = config.slow_loop and config.schedule.online_learning
    worker = SlowWorker(config) if learning else None
    robot = wire.UdpRobot(address, n, spin=spin)
    try:
        spin_s = runner.SPIN_S if spin else 0.0
        loop = runner.ControlLoop(config, worker, spin_s, step, say, priority)
        if worker is not None:
            worker.wait_ready()
        if priority > 0:
            refused = scheduling.lock_memory()
            if refused:
                say(f"  {refused}")
        t0 = time.monotonic() + 0.2
        robot.start(t0)
        say(f"{label}: running {config.run.duration_s:g} s on the clock …")
        return loop.run(robot, out / f"controller-{label}.log", t0, say)
    finally:
        scheduling.unlock_memory()
        robot.close()
        if proc is not None:
            proc.join(timeout=30 + config.run.duration_s)
        if worker is not None:
            worker.close()


def _offline(config):
    from nacjax.scenario.program import run_configs

    plant, _, logs, _ = run_configs([config])
    return np.asarray(logs.t[0]), np.asarray(logs.e[0])


def _stats(x) -> dict:
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0}
    return {
        "n": int(x.size),
        "p50": float(np.median(x)),
        "p99": float(np.percentile(x, 99)),
        "max": float(x.max()),
    }


def _deadlines(ctrl: dict, robot: dict) -> dict:
    busy = ctrl["updating"][:, 0] > 0
    out = {}
    for part, sel in (("all", np.ones_like(busy)), ("updating", busy), ("not_updating", ~busy)):
        out[part] = {
            "latency_s": _stats(ctrl["latency_s"][sel, 0]),
            "late_s": _stats(ctrl["late_s"][sel, 0]),
        }
    out["missed"] = int(np.sum(robot["missed"]))
    if "late" in robot:  # the simulated robot's own lateness: its state sent after its start
        late = robot["late"][:, 0]
        out["robot_late_s"] = _stats(late)
        dt = robot["meta"]["dt"]
        out["missed_robot_late"] = int(np.sum((robot["missed"][:, 0] > 0) & (late > 0.5 * dt)))
    out["held"] = bool(np.any(robot["held"]))
    out["round_trip_s"] = _stats(robot["rtt"][:, 0])
    out["ticks"] = {"controller": int(len(ctrl["tick"])), "robot": int(len(robot["tick"]))}
    return out


def run_realtime(
    name,
    out=None,
    overrides=None,
    model=None,
    network=None,
    force=False,
    progress=True,
    systems=None,
    robot=None,
    spin=False,
    step="auto",
    priority=scheduling.PRIORITY,
):
    """Run scenario ``name``'s protocol on the simulated robot in real time (see the
    module); returns the metrics. ``systems``: labels of :func:`systems_of` to run
    (default all); ``robot``: ``(host, port)`` of a robot already running (one system;
    its log is its own, so the tracking error is that of the measured ``q``); ``spin``,
    ``step``, ``priority``: see :func:`run_system`."""
    config, notes = _on_the_clock(name, overrides, model, network)
    config.preflight()
    chosen = {k: v for k, v in systems_of(config).items() if systems is None or k in systems}
    if not chosen or (robot is not None and len(chosen) != 1):
        known = ", ".join(systems_of(config))
        raise ValueError(f"choose {'one system' if robot else 'systems'} of {name}: {known}")
    run = runs.start(
        Path("runs") / f"realtime-{name}" if out is None else out,
        {"scenario": name, "config": config_dict(config), "systems": list(chosen)},
        what="real-time run",
        finished="metrics.json",
        force=force,
        progress=progress,
    )
    results, curves, windows = {}, {}, config.windows()
    for label, extra in chosen.items():
        cfg = with_overrides(config, extra)
        loop = run_system(cfg, run.out, label, run.say, robot, spin, step, priority)
        results[label], curves[label] = _measured(run, cfg, label, loop, windows)
    return _report(run, name, config, results, curves, notes)


def _on_the_clock(name, overrides, model, network):
    """``(config, notes)``: scenario ``name`` as it runs on the clock, where an update's
    weights cannot act at the tick it starts (a latency of at least
    :data:`MIN_LATENCY_S`, a multiple of the block; said in a note)."""
    overrides = dict(overrides or {})
    config = get_config(name, overrides, model, network)
    notes = []
    if config.slow_loop and config.schedule.latency_s < MIN_LATENCY_S:
        # an update takes time: its weights cannot be in use at the tick it starts
        block = config.schedule.block_s
        latency = math.ceil(MIN_LATENCY_S / block - 1e-9) * block  # a multiple of the block
        overrides["schedule.latency_s"] = latency
        config = get_config(name, overrides, model, network)
        notes.append(
            f"schedule.latency_s = {latency:g} s (the paper's: the update 'finishes "
            "about 0.5 s after it starts'), not the scenario's 0: on the clock an update's "
            "weights cannot act at the tick it starts; the offline runs beside use the same"
        )
    return config, notes


def _measured(run: runs.Run, cfg, label: str, loop: dict, windows):
    """``(result, error)`` of system ``label`` from its logs: the tracking error on the
    clock beside the same run offline, its deadlines and updates."""
    ctrl = read_log(run.out / f"controller-{label}.log")
    robot_log = run.out / f"robot-{label}.log"
    seen = read_log(robot_log) if robot_log.exists() else _as_robot_log(ctrl)
    run.say(f"{label}: the same run offline …")
    t_off, e_off = _offline(cfg)
    k = seen["tick"][:, 0].astype(int)
    e = seen["q"] - np.asarray(_reference_q(cfg))[k]
    ts, es = cfg.samples(t_off[k], e)
    ts_o, es_o = cfg.samples(t_off, e_off)
    result = {
        "frobenius": window_frobenius(ts, es, windows),
        "frobenius_offline": window_frobenius(ts_o, es_o, windows),
        **per_joint_norms(es),
        "max_abs_error_difference": float(np.max(np.abs(e - e_off[k]))) if len(k) else None,
        "step": loop["step"],
        "deadlines": _deadlines(ctrl, seen),
        "updates": loop["updates"],
    }
    return result, e


def _report(run: runs.Run, name: str, config, results: dict, curves: dict, notes: list):
    """The figures, ``table.md`` and ``metrics.json`` of the systems run."""
    windows = config.windows()
    joints = list(config.make_plant().joint_names)
    metrics = {
        "joints": joints,
        "windows": windows,
        "systems": results,
        "rate_hz": config.run.control_hz,
        "notes": notes,
    }
    from nacjax.plotting import error_figure, latency_figure

    ticks = min(len(c) for c in curves.values())  # a system stopped early: up to there
    error_figure(
        run.out / "tracking_error.png",
        np.arange(ticks) / config.run.control_hz,
        {label: c[:ticks] for label, c in curves.items()},
        joints,
        f"{name} in real time: absolute tracking error",
    )
    logs = {label: read_log(run.out / f"controller-{label}.log") for label in results}
    latency_figure(run.out / "latency.png", logs, config.run.control_hz)
    table = [f"# {name} in real time", "", *_tables(windows, results)]
    table += [f"\nNote: {x}" for x in notes]
    run.write_text("table.md", "\n".join(table) + "\n")
    return run.finish("metrics.json", metrics)


def _as_robot_log(ctrl: dict) -> dict:
    """For a robot of one's own: its ticks and the measured ``q`` the controller logged."""
    none = np.zeros((0, 1))
    return {"tick": ctrl["tick"], "q": ctrl["q"], "missed": none, "held": none, "rtt": none}


def _reference_q(config):
    plant = config.make_plant()
    return runner.references(config.make_reference(plant), config.n_ticks, plant.control_dt)[0]


def _tables(windows, systems) -> list[str]:
    head = "| system | " + " | ".join(f"[{a:g},{b:g}] s" for a, b in windows) + " |"
    lines = [
        "Frobenius norm of the tracking error (rad) per window, real time and offline:",
        "",
        head,
        "|---|" + "---|" * len(windows),
    ]
    for label, s in systems.items():
        lines.append(
            f"| {label}, real time | " + " | ".join(f"{x:.4f}" for x in s["frobenius"]) + " |"
        )
        lines.append(
            f"| {label}, offline | " + " | ".join(f"{x:.4f}" for x in s["frobenius_offline"]) + " |"
        )
    lines += [
        "",
        "Deadlines: read-to-write latency and the state's lateness against the tick's start (ms), commands the robot missed:",
        "",
    ]
    lines += [
        "| system | step | ticks | latency p50 / p99 / max | with an update running: p99 / max | late p99 / max | missed | largest error difference to offline (rad) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, s in systems.items():
        d = s["deadlines"]
        lat, up, late = d["all"]["latency_s"], d["updating"]["latency_s"], d["all"]["late_s"]

        def ms(st, key):
            return f"{1e3 * st[key]:.3f}" if st.get("n") else "—"

        lines.append(
            f"| {label} | {s['step']} | {d['ticks']['controller']} | {ms(lat, 'p50')} / {ms(lat, 'p99')} / {ms(lat, 'max')} | "
            f"{ms(up, 'p99')} / {ms(up, 'max')} | {ms(late, 'p99')} / {ms(late, 'max')} | {d['missed']} | "
            f"{s['max_abs_error_difference']:.2e} |"
        )
    ups = [(label, u) for label, s in systems.items() for u in s["updates"]]
    if ups:
        lines += ["", "Slow updates: start, seconds in the worker, back before their tick:", ""]
        lines += ["| system | start s | seconds | in time | accepted |", "|---|---|---|---|---|"]
        for label, u in ups:
            if not u["started"]:  # the last update still ran at its start
                lines.append(f"| {label} | {u['start_s']:g} | — | skipped | — |")
                continue
            in_time = u.get("back_tick", np.inf) <= u["apply_tick"]
            lines.append(
                f"| {label} | {u['start_s']:g} | {u.get('seconds', float('nan')):.3f} | {'yes' if in_time else 'no'} | {u.get('accepted')} |"
            )
    return lines
