"""The robot interface over UDP on loopback, the way robot drivers talk.

The robot sends its state every tick, ``STATE``: the tick's number, its time (s), the
measured ``q`` and ``q̇`` and a flag (1 while its watchdog holds). The controller answers
with ``COMMAND``: the number of the state it answers and ``θ_m``. Numbers are float64
(the tick as one). Before the first tick the controller sends ``HELLO`` with the start
time on the shared monotonic clock (``time.monotonic``); the robot answers ``READY``.

:class:`UdpRobot` is the controller's side: ``read() -> (t, q, qd)``, ``write(theta_m)``.
"""

from __future__ import annotations

import socket
import struct
import time

import numpy as np

HELLO, READY = b"nacjax-hello", b"nacjax-ready"


def state_packet(k: int, t: float, q, qd, held: bool) -> bytes:
    return np.concatenate([[k, t], q, qd, [float(held)]]).astype("<f8").tobytes()


def parse_state(data: bytes, n: int):
    x = np.frombuffer(data, "<f8")
    return int(x[0]), float(x[1]), x[2 : 2 + n], x[2 + n : 2 + 2 * n], bool(x[2 + 2 * n])


def command_packet(k: int, theta_m) -> bytes:
    return np.concatenate([[k], theta_m]).astype("<f8").tobytes()


def parse_command(data: bytes):
    x = np.frombuffer(data, "<f8")
    return int(x[0]), x[1:]


def sleep_until(deadline: float, spin_s: float = 0.0) -> None:
    """Sleep until ``deadline`` on ``time.monotonic`` (an absolute time: no drift); the
    last ``spin_s`` spinning, so that the thread is awake and its core warm at the
    deadline (docs/realtime.md measures what that buys)."""
    left = deadline - spin_s - time.monotonic()
    if left > 0:
        time.sleep(left)
    while spin_s and time.monotonic() < deadline:
        pass


class RobotTimeout(ConnectionError):
    """The robot sent no state within the timeout."""


class UdpRobot:
    """A robot that streams its state by UDP (:mod:`nacjax.realtime.sim_robot`, or a
    driver of one's own speaking :mod:`this protocol <nacjax.realtime.wire>`)."""

    def __init__(self, address: tuple[str, int], n_joints: int, spin: bool = False):
        self.address, self.n, self.spin = address, int(n_joints), spin
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.tick = -1  # the tick of the last state read
        self.held = False

    def start(self, t0: float, timeout: float = 10.0) -> None:
        """Ask the robot to start its first tick at ``t0`` (monotonic clock)."""
        self.sock.settimeout(timeout)
        self.sock.sendto(HELLO + struct.pack("<d", t0), self.address)
        try:
            data, _ = self.sock.recvfrom(64)
        except TimeoutError:
            raise RobotTimeout(f"no robot answers at {self.address}") from None
        if data != READY:
            raise RobotTimeout(f"{self.address} answered {data[:20]!r}, not a nacjax robot")

    def read(self, timeout: float):
        """``(t, q, qd)`` of the newest state (waiting up to ``timeout`` s for one newer
        than the last read; with ``spin``, polling, the thread kept awake); older
        packets still queued are dropped."""
        size = 8 * (3 + 2 * self.n)
        data = self._poll(size, timeout) if self.spin else self._wait(size, timeout)
        if data is None:
            raise RobotTimeout(f"no state from the robot within {timeout * 1e3:.0f} ms")
        self.sock.setblocking(False)
        try:  # the newest one, if more have queued up
            while True:
                data = self.sock.recv(size)
        except BlockingIOError:
            pass
        k, t, q, qd, self.held = parse_state(data, self.n)
        self.tick = k
        return t, q, qd

    def _wait(self, size: int, timeout: float):
        """A packet by one blocking read of at most ``timeout`` s (``None``: none)."""
        self.sock.settimeout(timeout)
        try:
            return self.sock.recv(size)
        except TimeoutError:
            return None

    def _poll(self, size: int, timeout: float):
        """A packet by non-blocking reads for at most ``timeout`` s (``None``: none)."""
        self.sock.setblocking(False)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                return self.sock.recv(size)
            except BlockingIOError:
                continue
        return None

    def write(self, theta_m) -> None:
        """The command for the state read last."""
        self.sock.sendto(command_packet(self.tick, theta_m), self.address)

    def close(self) -> None:
        self.sock.close()
