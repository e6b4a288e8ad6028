"""Ctrl-C and SIGTERM end a command at once, and the same way every time.

A ``KeyboardInterrupt`` raised wherever the main thread happens to be can land inside
JAX (a compile, a compiled call, a garbage-collection callback): it is then swallowed
(the run goes on and ends with status 0), or the process dies in C++ while it unwinds.
Instead, while :func:`stop_at_once` is active, no exception is raised: the signal's
number is written to a pipe (``signal.set_wakeup_fd``, done by Python's C-level
handler in whichever thread the signal lands on), and a thread of ours that waits on
that pipe prints the command's message and ends the process with ``os._exit`` (130
for SIGINT, 143 for SIGTERM) at once, even while the main thread is in a compiled
call. Nothing unwinds through JAX. Every file nacjax writes is written whole or not
at all (``storage.write_bytes_atomic``), and long work saves each piece as it
finishes, so what had finished is there for ``--resume``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable

EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
_CLEANUPS: list[Callable[[], object]] = []


@contextlib.contextmanager
def cleanup(fn: Callable[[], object]):
    """Within this block, a stop runs ``fn`` before the process ends (removing a lock
    file, say): quick file work only, nothing that touches JAX."""
    _CLEANUPS.append(fn)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            _CLEANUPS.remove(fn)


@contextlib.contextmanager
def stop_at_once(message: Callable[[int], str]):
    """Within this block, SIGINT/SIGTERM print ``message(signum)`` and exit at once.

    Outside the main thread this does nothing (signals reach only the main thread's
    handlers); a signal the process was started with ignored (``nohup``) stays ignored.
    """
    sigs = [s for s in EXIT_STATUS if signal.getsignal(s) not in (signal.SIG_IGN, None)]
    if not sigs or threading.current_thread() is not threading.main_thread():
        yield
        return
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)

    def stop(signum: int):
        for fn in reversed(_CLEANUPS):
            with contextlib.suppress(Exception):
                fn()
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.write(message(signum) + "\n")
            sys.stderr.flush()
        os._exit(EXIT_STATUS.get(signum, 130))

    def watch():
        data = os.read(read_end, 1)  # b"" once the block ends and the pipe closes
        if data:
            stop(data[0])

    previous = {s: signal.signal(s, lambda signum, frame: stop(signum)) for s in sigs}
    previous_fd = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    watcher = threading.Thread(target=watch, name="nacjax-stop", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        signal.set_wakeup_fd(previous_fd)
        for s, handler in previous.items():
            signal.signal(s, handler)
        os.close(write_end)
        watcher.join()
        os.close(read_end)
