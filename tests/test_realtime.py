"""The real-time runner against the simulated robot: the same run as offline where every
command is in time (the offline program is the reference), slow updates computed in
the background and swapped in at their tick, and a killed controller leaving the robot
held by its watchdog with the logs readable. Timing targets are in benchmarks."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from nacjax.realtime import LogWriter, read_log, wire

# pendulum-friction at 50 Hz, 6 s: adaptation from 1 s, the buffer from 0 s, updates
# at 2 and 4 s taking effect 1 s later (time enough for the worker on a busy machine)
SHORT = {
    "run.duration_s": 6.0,
    "run.control_hz": 50.0,
    "run.metric_hz": 50.0,
    "law.adapt_on_s": 1.0,
    "schedule.collect_on_s": 0.0,
    "schedule.first_update_s": 2.0,
    "schedule.slow_period_s": 2.0,
    "schedule.buffer_s": 2.0,
    "schedule.buffer_hz": 50.0,
    "schedule.latency_s": 1.0,
    "update.steps": 20,
}


def test_a_log_is_read_up_to_its_last_whole_row(tmp_path):
    path = tmp_path / "x.log"
    log = LogWriter(path, {"t": 1, "q": 3}, flush_every=2, meta={"dt": 0.01})
    for k in range(5):
        log.write(t=k * 0.01, q=[k, 2 * k, 3 * k])
    log.flush()
    data = path.read_bytes()
    path.write_bytes(data[:-12])  # a crash in the middle of the last row
    got = read_log(path)
    assert got["meta"] == {"dt": 0.01} and got["q"].shape == (4, 3)
    np.testing.assert_array_equal(got["q"][:, 1], [0, 2, 4, 6])


def test_the_run_on_the_clock_is_the_offline_run_with_its_slow_updates(tmp_path):
    """System I on the simulated robot: with every command in time, the tracking error
    equals the offline program's (float32 rounding, and the update computed outside the
    batched program), both slow updates come back before their tick and act there."""
    from nacjax.realtime import run_realtime

    m = run_realtime("pendulum-friction", tmp_path / "rt", SHORT, systems=["I"], progress=False)
    s = m["systems"]["I"]
    d = s["deadlines"]
    assert d["ticks"] == {"controller": 300, "robot": 300} and not d["held"]
    assert [u["start_s"] for u in s["updates"]] == [2.0, 4.0]
    assert all(u["back_tick"] <= u["apply_tick"] for u in s["updates"])
    ctrl = read_log(tmp_path / "rt" / "controller-I.log")
    swapped = np.flatnonzero(ctrl["swapped"][:, 0])
    np.testing.assert_array_equal(swapped, [u["apply_tick"] for u in s["updates"]])
    if d["missed"] == 0:
        assert s["max_abs_error_difference"] < 1e-4
        np.testing.assert_allclose(s["frobenius"], s["frobenius_offline"], rtol=1e-4)
    else:  # a machine too busy for 20 ms ticks: the misses are what the run reports
        pytest.skip(f"{d['missed']} commands came late on this machine")
    for name in ("metrics.json", "table.md", "tracking_error.png", "latency.png"):
        assert (tmp_path / "rt" / name).is_file()


def test_a_killed_controller_leaves_the_robot_held_by_its_watchdog(tmp_path):
    """The robot and the controller as separate processes, speaking UDP; the controller
    killed mid-run (SIGKILL: no clean-up of its own). The robot's watchdog holds within
    its 0.2 s, the robot stops on its own, and both logs read up to the end."""
    sets = [a for k, v in SHORT.items() for a in ("--set", f"{k}={v}")]
    sets += ["--set", "run.duration_s=30"]
    robot = subprocess.Popen(
        [sys.executable, "-m", "nacjax.realtime.sim_robot", "--scenario", "pendulum-friction"]
        + sets
        + ["--port", "0", "--log", str(tmp_path / "robot.log")],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = robot.stdout.readline()
        assert "listening on" in line, line
        address = line.split()[-1]
        out = tmp_path / "ctrl"
        ctrl = subprocess.Popen(
            [sys.executable, "-m", "nacjax", "realtime", "--scenario", "pendulum-friction"]
            + sets
            + ["--systems", "II", "--robot", address, "--out", str(out), "--no-progress"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        log = out / "controller-II.log"
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if log.exists() and len(read_log(log)["tick"]) >= 100:  # 2 s on the clock
                break
            time.sleep(0.2)
        os.kill(ctrl.pid, signal.SIGKILL)
        ctrl.wait()
        assert robot.wait(timeout=60) == 0
    finally:
        for p in (robot,):
            if p.poll() is None:
                p.kill()
    got = read_log(tmp_path / "robot.log")
    dt = got["meta"]["dt"]
    held = np.flatnonzero(got["held"][:, 0])
    answered = np.flatnonzero((got["missed"][:, 0] == 0) & (got["held"][:, 0] == 0))
    assert held.size and answered.size >= 100
    gap = (held[0] - answered[-1]) * dt
    assert 0.2 - dt <= gap <= 0.2 + 2 * dt, gap  # held at the watchdog's timeout
    # held: the command is the position where it stopped, tick after tick
    np.testing.assert_allclose(got["theta_m"][held], got["theta_m"][held[:1]].repeat(held.size, 0))
    assert got["tick"][-1, 0] * dt <= got["tick"][held[0], 0] * dt + 1.0 + 2 * dt  # stopped
    logged = read_log(log)["tick"][:, 0]
    np.testing.assert_array_equal(logged, np.arange(logged.size))  # whole rows, in order


def test_a_robot_that_does_not_answer_is_one_message(tmp_path, capsys):
    from nacjax.cli import main as cli_main

    argv = ["realtime", "--scenario", "pendulum-friction", "--out", str(tmp_path / "a")]
    assert cli_main([*argv, "--systems", "III"]) == 2
    assert "choose systems of pendulum-friction: I, II" in capsys.readouterr().err
    assert cli_main([*argv, "--priority", "120"]) == 2
    assert "--priority 120: give 0 (none) to 99" in capsys.readouterr().err
    argv = [*argv, "--set", "run.duration_s=2", "--systems", "II", "--no-progress"]
    assert cli_main([*argv, "--robot", "127.0.0.1:9"]) == 2  # the discard port: silence
    assert "no robot answers at" in capsys.readouterr().err


@pytest.mark.parametrize("spin", [False, True])
def test_a_robot_read_by_polling_or_waiting_gives_the_newest_state(spin):
    """``UdpRobot.read`` with ``spin`` (non-blocking polls, the thread awake) or without
    (one blocking read): the newest of the states queued, and a timeout as one error;
    ``sleep_until`` with a spin returns at the deadline, not before."""
    robot = wire.UdpRobot(("127.0.0.1", 9), 2, spin=spin)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = robot.sock.getsockname()[1]
        for k in (3, 4):
            q = np.full(2, 0.1 * k)
            sender.sendto(wire.state_packet(k, 0.01 * k, q, -q, False), ("127.0.0.1", port))
        time.sleep(0.05)
        t, q, qd = robot.read(0.5)
        assert robot.tick == 4 and t == pytest.approx(0.04)
        np.testing.assert_allclose(q, [0.4, 0.4])
        np.testing.assert_allclose(qd, [-0.4, -0.4])
        with pytest.raises(wire.RobotTimeout, match="no state from the robot within 20 ms"):
            robot.read(0.02)
        deadline = time.monotonic() + 0.01
        wire.sleep_until(deadline, spin_s=0.005 if spin else 0.0)
        assert time.monotonic() >= deadline
    finally:
        robot.close()
        sender.close()


def test_the_loop_the_robot_and_the_worker_each_have_their_core():
    from nacjax.realtime.scheduling import core_of

    assert [core_of(r, [0]) for r in ("loop", "robot", "worker")] == [None] * 3
    assert [core_of(r, [4, 5]) for r in ("loop", "robot", "worker")] == [4, 5, None]
    assert [core_of(r, [0, 1, 2, 3]) for r in ("loop", "robot", "worker")] == [0, 1, None]
    with pytest.raises(ValueError, match="role must be one of"):
        core_of("viewer", [0, 1])


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux scheduling calls")
def test_placing_the_loop_pins_it_and_restoring_undoes_it():
    """On its thread (as the loop's): its core and SCHED_FIFO where permitted (else
    one sentence saying so), and both undone by ``restore``."""
    import threading

    from nacjax.realtime import scheduling

    seen = {}

    def loop():
        before = (os.sched_getaffinity(0), os.sched_getscheduler(0))
        placed = scheduling.place("loop", scheduling.PRIORITY)
        seen["in"] = (os.sched_getaffinity(0), os.sched_getscheduler(0), placed.refused)
        scheduling.restore(placed)
        seen["after"] = (os.sched_getaffinity(0), os.sched_getscheduler(0))
        seen["before"] = before

    thread = threading.Thread(target=loop)
    thread.start()
    thread.join()
    cores, policy, refused = seen["in"]
    if len(seen["before"][0]) >= 2:
        assert cores == {min(seen["before"][0])}
    assert policy == os.SCHED_FIFO or "not permitted" in refused
    assert seen["after"] == seen["before"]
