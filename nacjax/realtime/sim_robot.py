"""A simulated robot in its own process, on the clock: MuJoCo C (or MJX) stepping a
scenario's plant in real time and talking :mod:`~nacjax.realtime.wire` by UDP.

Each tick ``k`` starts at ``t0 + k Δt`` (absolute deadlines): the robot sends its
measured state, waits for the command answering it until ``t0 + (k + budget) Δt``,
and steps one control period of physics with it; a command that has not arrived by
then is missed (the previous one is held, as a robot's servo holds its last set-point)
and the robot logs it. The plant is the scenario's (its drive, payload schedule,
friction and sensor noise, the same noise keys as the offline run), so with every
command in time the run is the offline experiment's, tick for tick.

The watchdog, like a robot's (Rethink's times out after 0.2 s): if no command has come
for ``watchdog_s``, the robot holds its position (the command becomes the joint
positions of that moment) until the end, logs when, and stops ``linger_s`` later.

    python -m nacjax.realtime.sim_robot --scenario baxter-exp2 --port 7600 --log robot.log
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import pickle
import socket
import struct
import sys
import time

import numpy as np

from nacjax.realtime import scheduling, wire
from nacjax.realtime.logfile import LogWriter


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """What the simulated robot simulates and how it keeps time.

    Attributes:
      scenario: the resolved scenario config whose plant it is, pickled (read in the
        robot's process after it took its core: :meth:`config`).
      log: its log file (:mod:`~nacjax.realtime.logfile`).
      budget: the fraction of a tick it waits for the command of that tick.
      watchdog_s: no command for this long and it holds its position.
      linger_s: it stops this long after the watchdog holds.
      priority: its ``SCHED_FIFO`` priority on the clock (0: the default scheduler).
    """

    scenario: bytes
    log: str
    budget: float = 0.8
    watchdog_s: float = 0.2
    linger_s: float = 1.0
    priority: int = scheduling.PRIORITY


def robot_spec(config, log, **kw) -> RobotSpec:
    """The :class:`RobotSpec` of a resolved scenario config."""
    return RobotSpec(pickle.dumps(config), str(log), **kw)


def _plant_program(spec: RobotSpec):
    import jax

    import nacjax
    from nacjax import plants

    try:  # each step on the calling thread, the one under the robot's priority
        jax.config.update("jax_cpu_enable_async_dispatch", False)
    except (AttributeError, KeyError, ValueError):
        pass
    config = pickle.loads(spec.scenario)
    plant = config.make_plant()
    inputs, _ = config.traced_inputs(plant)
    variation = inputs.variation

    def first(q0, key):
        state = plants.reset(plant, q0)
        key, k_obs = jax.random.split(key)
        return state, key, plants.observe(plant, variation, state, k_obs)

    def advance(state, key, theta_m):
        state = plants.step(plant, variation, state, theta_m)
        key, k_obs = jax.random.split(key)
        return state, key, plants.observe(plant, variation, state, k_obs)

    start = nacjax.jit(first, mjx=plant.physics == "mjx")
    step = nacjax.jit(advance, mjx=plant.physics == "mjx")
    state, key, meas = start(inputs.q0, inputs.key)
    jax.block_until_ready(step(state, key, np.asarray(inputs.q0, np.float32)))  # compiled now
    return config, plant, (state, key, meas), step


def serve(spec: RobotSpec, port: int = 0, ready=None) -> int:
    """Run the robot (blocking); ``ready``: a connection told the bound port once the
    plant's program is compiled. Returns the number of missed commands. The process
    takes the robot's core, off the control loop's, and its physics runs on the
    thread that keeps the clock (:mod:`~nacjax.realtime.scheduling`)."""
    scheduling.place("robot")  # before JAX starts its threads: they inherit it
    config, plant, (state, key, meas), step = _plant_program(spec)
    n, dt, n_ticks = plant.n_joints, plant.control_dt, config.n_ticks
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    refused = scheduling.lock_memory() if spec.priority > 0 else None
    if refused:
        print(f"robot: {refused}", file=sys.stderr, flush=True)
    if ready is not None:
        ready.send(sock.getsockname()[1])
    else:
        print(f"robot: listening on 127.0.0.1:{sock.getsockname()[1]}", flush=True)
    sock.settimeout(120.0)
    while True:  # HELLO: the controller's address and the start time
        data, controller = sock.recvfrom(64)
        if data.startswith(wire.HELLO):
            (t0,) = struct.unpack("<d", data[len(wire.HELLO) :])
            break
    sock.sendto(wire.READY, controller)
    columns = {"tick": 1, "t": 1, "q": n, "qd": n, "theta_m": n, "missed": 1, "held": 1}
    columns |= {"rtt": 1, "late": 1}  # the command's round trip; the state sent after start
    log = LogWriter(spec.log, columns, meta={"dt": dt, "t0": t0, "n_joints": n})
    command = np.asarray(state.data.qpos, np.float32)  # at rest where it starts
    last_heard, held_at, missed = t0, None, 0
    placed = scheduling.place("robot", spec.priority)
    if placed.refused:
        print(f"robot: {placed.refused}", file=sys.stderr, flush=True)
    gc.collect()  # then off while the clock runs, as the control loop's (runner.ControlLoop.run)
    collecting = gc.isenabled()
    gc.disable()
    try:
        for k in range(n_ticks):
            start = t0 + k * dt
            wire.sleep_until(start)
            q, qd = np.asarray(state.data.qpos), np.asarray(state.data.qvel)
            sent = time.monotonic()
            held = held_at is not None
            sock.sendto(
                wire.state_packet(k, k * dt, np.asarray(meas.q), np.asarray(meas.qd), held),
                controller,
            )
            got, rtt = _command_for(sock, k, start + spec.budget * dt)
            now = time.monotonic()
            if got is not None:
                last_heard, rtt = now, rtt - sent
                if not held:
                    command = got.astype(np.float32)
            elif not held:
                missed += 1
            if not held and now - last_heard > spec.watchdog_s:
                held_at, command = now, q.astype(np.float32)  # hold where it is
            log.write(
                tick=k,
                t=k * dt,
                q=q,
                qd=qd,
                theta_m=command,
                missed=got is None and not held,
                held=held_at is not None,
                rtt=rtt,
                late=sent - start,
            )
            if held_at is not None and now - held_at > spec.linger_s:
                break
            state, key, meas = step(state, key, command)
    finally:
        if collecting:
            gc.enable()
        log.close()
        sock.close()
    return missed


def _command_for(sock, k: int, deadline: float):
    """The command answering state ``k``, or ``None`` if it has not come by ``deadline``
    (answers to earlier states are dropped); with the time it came."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return None, np.nan
        sock.settimeout(left)
        try:
            data = sock.recv(4096)
        except TimeoutError:
            return None, np.nan
        if data.startswith(wire.HELLO):
            continue
        tick, theta_m = wire.parse_command(data)
        if tick == k:
            return theta_m, time.monotonic()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--set", action="append", metavar="FIELD=VALUE")
    ap.add_argument("--model")
    ap.add_argument("--network")
    ap.add_argument("--port", type=int, default=7600, help="UDP port (0: any free one, printed)")
    ap.add_argument("--log", required=True)
    ap.add_argument("--watchdog-s", type=float, default=0.2, dest="watchdog_s")
    ap.add_argument("--priority", type=int, default=scheduling.PRIORITY, help="SCHED_FIFO; 0: none")
    args = ap.parse_args(argv)
    from nacjax.scenario import get_config, parse_set

    config = get_config(args.scenario, parse_set(args.set), args.model, args.network)
    spec = robot_spec(config, args.log, watchdog_s=args.watchdog_s, priority=args.priority)
    missed = serve(spec, args.port)
    print(f"robot: {missed} commands missed; log in {args.log}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
