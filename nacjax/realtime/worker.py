"""The slow updates of a real-time run, in a process of their own beside the control
loop, below everything else (:mod:`~nacjax.realtime.scheduling`): an update (a few
hundred milliseconds of backpropagation) never delays the control loop or the robot.

The loop sends the buffer, ``â``, the regressor in use and the update's key as the
offline slow loop has them at the block's end; the worker runs
:func:`nacjax.loops.slow_update.slow_update` (compiled once, at start) and sends back
the new regressor, its :class:`~nacjax.loops.slow_update.UpdateInfo` and how long it
took.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import time

from nacjax.realtime import scheduling


def _serve(blob: bytes, conn) -> None:
    scheduling.place("worker")  # before JAX starts its threads: they inherit it
    import jax
    import numpy as np

    import nacjax
    from nacjax.loops.buffer import Buffer
    from nacjax.loops.slow_update import slow_update

    config = pickle.loads(blob)  # (the config's modules import JAX: after the placing)
    plant = config.make_plant()
    controller = config.make_controller(plant)
    _, schedule = config.traced_inputs(plant)
    slow_cfg = config.slow()
    dt_buffer = plant.control_dt * slow_cfg.buffer_stride

    def update(reg, a, theta_m, q, qd, count, key):
        buf = Buffer(theta_m=theta_m, q=q, qd=qd, count=count)
        return slow_update(
            controller.network, slow_cfg.update, reg, a, buf, dt_buffer, key, schedule.update
        )

    fn = nacjax.jit(update, mjx=False)
    inputs, _ = config.traced_inputs(plant)
    empty = np.zeros((slow_cfg.buffer_capacity, plant.n_joints), np.float32)
    reg = jax.device_get(inputs.net.regressor)
    a, key = np.asarray(inputs.net.a), np.asarray(jax.random.PRNGKey(0))
    jax.block_until_ready(fn(reg, a, empty, empty, empty, np.int32(0), key))  # compiled now
    conn.send(("ready", None))
    while True:
        msg = conn.recv()
        if msg is None:
            return
        t = time.perf_counter()
        reg, info = jax.device_get(fn(*msg))
        conn.send(("done", (reg, info, time.perf_counter() - t)))


class SlowWorker:
    """The worker process of a resolved scenario config: :meth:`submit` an update,
    :meth:`poll` for its result."""

    def __init__(self, config):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(pickle.dumps(config), child), daemon=True)
        self._proc.start()
        self.busy_since: float | None = None

    def wait_ready(self, timeout: float = 600.0) -> None:
        deadline = time.monotonic() + timeout
        while not self._conn.poll(0.2):
            if not self._proc.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(
                    f"the slow-update worker did not start (exit code {self._proc.exitcode})"
                )
        self._conn.recv()

    def submit(self, reg, a, buffer, key) -> bool:
        """Start an update (``buffer``: a :func:`~nacjax.loops.buffer.host_buffer`);
        ``False`` (nothing started) while the last one still runs."""
        if self.busy_since is not None:
            return False
        self._conn.send((reg, a, buffer.theta_m, buffer.q, buffer.qd, buffer.count, key))
        self.busy_since = time.monotonic()
        return True

    def poll(self):
        """``(regressor, info, seconds)`` of a finished update, else ``None``."""
        if self.busy_since is None or not self._conn.poll():
            return None
        _, result = self._conn.recv()
        self.busy_since = None
        return result

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()
