"""Ctrl-C in a real terminal ends a command the same way every time: status 130 and
one line, at once, whether it comes while Python starts, while JAX traces and
compiles, or while the compiled program runs; never a traceback, a crash or a run
that goes on. The terminal is a pseudo-terminal whose ^C the kernel turns into
SIGINT for the command's process group, as a shell's would."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {
    **os.environ,
    "JAX_COMPILATION_CACHE_DIR": str(ROOT / ".jax_cache"),
    "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0.5",
}


def _in_terminal(argv, delay: float, after: bytes = b"", key: bytes = b"\x03"):
    """Run ``argv`` on a pseudo-terminal, type ``key`` ``delay`` s after the terminal
    first shows ``after`` (after the start for ``b""``); ``(exit status, seconds from
    the key to the end, what the terminal showed)``."""
    pid, fd = pty.fork()
    if pid == 0:  # the child: a new session whose controlling terminal is the pty
        # as a shell starts a foreground job: SIGINT at its default (a test runner
        # may have it ignored, and an ignored signal stays ignored across exec)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.execve(sys.executable, [sys.executable, *argv], ENV)
    shown, t0, sent, status = b"", time.monotonic(), None, None
    seen = time.monotonic() if not after else None
    while status is None:
        if seen is None and after in shown:
            seen = time.monotonic()
        if sent is None and seen is not None and time.monotonic() - seen >= delay:
            os.write(fd, key)
            sent = time.monotonic()
        if select.select([fd], [], [], 0.02)[0]:
            try:
                shown += os.read(fd, 65536)
            except OSError:  # the child closed the terminal
                pass
        done, st = os.waitpid(pid, os.WNOHANG)
        if done:
            status = os.waitstatus_to_exitcode(st)
        elif time.monotonic() - t0 > 300:
            os.kill(pid, signal.SIGKILL)
            pytest.fail("the command neither stopped nor finished")
    os.close(fd)
    lag = None if sent is None else time.monotonic() - sent
    return status, lag, shown.decode(errors="replace")


ARGV = ["-m", "nacjax", "experiment", "pendulum-friction", "--set", "duration_s=90", "--force"]


@pytest.mark.parametrize(
    "after,delay",
    [
        (b"", 1.5),
        (b"compiling", 0.0),
        (b"compiling", 1.0),
        (b"compiling", 3.0),
        (b"compiling", 6.0),
    ],
)
def test_ctrl_c_in_a_terminal_stops_at_once_and_cleanly(after, delay, tmp_path):
    """Five tries: while the command loads JAX, the plant and the network, then from
    the moment it starts tracing through compiling into the compiled run (which takes
    well over 6 s, so every ^C lands while it works). A ^C in the first instants,
    while Python itself starts and before nacjax runs, is Python's own."""
    status, lag, shown = _in_terminal([*ARGV, "--out", str(tmp_path / "o")], delay, after)
    assert status == 130, shown[-2000:]
    assert lag is not None and lag < 5.0, (lag, shown[-2000:])
    assert "nacjax experiment: interrupted; what finished is saved." in shown
    assert "Traceback" not in shown and "Exception ignored" not in shown
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_sigterm_during_the_run_is_the_same_stop_with_143(tmp_path):
    p = subprocess.Popen(
        [sys.executable, *ARGV, "--out", str(tmp_path / "o")],
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL),
    )
    time.sleep(6.0)
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143 and time.monotonic() - t0 < 5.0
    assert "nacjax experiment: terminated; what finished is saved." in err
    assert "Traceback" not in err
