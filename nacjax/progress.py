"""What a long run says as it goes: a context, not a flag handed down every call.

    from nacjax import progress
    progress.say("compiling …")          # printed, unless inside progress.quiet()
    with progress.quiet():
        run_two_systems(config)          # says nothing
    with progress.showing(flag):         # a command's --quiet, a caller's progress=...
        ...
    with progress.live():
        run_configs(configs)             # its learning programs report the simulated time

Lines are shown by default. A compiled program reports the simulated time it has reached
(on stderr, about every 5 %) only where it was made inside :func:`live` and lines are
shown: that report is part of the program (a callback compiled into it), so programs
made elsewhere stay as they were.
"""

from __future__ import annotations

import contextlib
import contextvars

_SHOWN: contextvars.ContextVar[bool] = contextvars.ContextVar("nacjax_progress", default=True)
_LIVE: contextvars.ContextVar[bool] = contextvars.ContextVar("nacjax_progress_live", default=False)


def shown() -> bool:
    """Whether progress lines are shown here (not inside :func:`quiet`)."""
    return _SHOWN.get()


def say(msg: str) -> None:
    """Print ``msg`` (stdout, flushed) unless progress lines are off."""
    if _SHOWN.get():
        print(msg, flush=True)


def in_programs() -> bool:
    """Whether a program compiled now reports the simulated time as it runs
    (inside :func:`live`, with lines shown)."""
    return _SHOWN.get() and _LIVE.get()


@contextlib.contextmanager
def showing(on: bool = True):
    """Progress lines on (``on``) or off within the block."""
    token = _SHOWN.set(bool(on))
    try:
        yield
    finally:
        _SHOWN.reset(token)


def quiet():
    """No progress lines within the block."""
    return showing(False)


@contextlib.contextmanager
def live():
    """Programs compiled within the block report the simulated time reached (where lines
    are shown)."""
    token = _LIVE.set(True)
    try:
        yield
    finally:
        _LIVE.reset(token)
