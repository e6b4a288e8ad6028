"""Where and how the processes of a real-time run are scheduled: the control loop on
the first CPU core, the simulated robot on the second, both under ``SCHED_FIFO`` where
the system allows it (as a robot's control loop runs); the slow-update worker on every
core under ``SCHED_BATCH`` at nice 10, below everything else (``SCHED_IDLE``, which
the records of 2026-12-22 used, starves it outright on a machine busy with other work). The loop's
and the robot's processes lock their memory (``mlockall``) before the clock starts.

A loop that shares its core with the robot is preempted by it: the robot wakes on the
command's arrival (UDP on loopback delivers it inside the loop's ``sendto``) and steps
its physics there, inside the loop's tick. Under the default scheduler a thread that
sleeps its period wakes when the kernel gets to it, after whatever else runs on its
core; ``SCHED_FIFO`` wakes it first. Memory the kernel pages out (a reclaimer that
writes cold pages back, as the development machine's does) costs a major page fault
when the loop next touches it; locked, it stays. docs/realtime.md has the
measurements. Where affinity, the policy or the lock cannot be had (not Linux, not
permitted) the process runs as the system puts it, and says so.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os

ROLES = ("loop", "robot", "worker")
PRIORITY = 50  # SCHED_FIFO priority of the loop and the robot (ros2_control's default)


def available() -> list[int]:
    """The cores this process may run on (``[]`` where that cannot be asked)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def core_of(role: str, cores: list[int]) -> int | None:
    """The core of ``role`` among ``cores`` (``None``: not pinned; the worker never is,
    nothing is on fewer than two)."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    if len(cores) < 2 or role == "worker":
        return None
    return {"loop": cores[0], "robot": cores[1]}[role]


@dataclasses.dataclass
class Placement:
    """What :func:`place` changed, for :func:`restore`, and what it could not."""

    cores: set[int] | None = None
    policy: tuple[int, int] | None = None
    refused: str | None = None


def place(role: str, priority: int = 0) -> Placement:
    """Pin the calling thread (and the threads it starts later) to ``role``'s core and,
    with ``priority`` > 0, run it under ``SCHED_FIFO`` at that priority; the worker
    under ``SCHED_BATCH`` at nice 10."""
    done = Placement()
    if role == "worker":
        try:
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except (AttributeError, OSError):
            pass
        try:
            os.nice(10)
        except (AttributeError, OSError):
            pass
        return done
    cores = available()
    core = core_of(role, cores)
    if core is not None:
        try:
            os.sched_setaffinity(0, {core})
            done.cores = set(cores)
        except OSError:
            pass
    if priority > 0:
        try:
            policy = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done.policy = policy
        except (AttributeError, OSError) as e:
            done.refused = f"SCHED_FIFO {priority} not permitted here ({e}); default scheduling"
    return done


def restore(done: Placement) -> None:
    """Undo what :func:`place` did."""
    try:
        if done.policy is not None:
            os.sched_setscheduler(0, done.policy[0], os.sched_param(done.policy[1]))
        if done.cores:
            os.sched_setaffinity(0, done.cores)
    except OSError:
        pass


MCL_CURRENT = 1


def lock_memory() -> str | None:
    """Lock every page the process has mapped into memory (``mlockall(MCL_CURRENT)``);
    ``None`` when done, else why not."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT) != 0:
            why = os.strerror(ctypes.get_errno())
            return f"memory not locked ({why}; RLIMIT_MEMLOCK or CAP_IPC_LOCK)"
    except (AttributeError, OSError) as e:
        return f"memory not locked ({e})"
    return None


def unlock_memory() -> None:
    try:
        ctypes.CDLL(None).munlockall()
    except (AttributeError, OSError):
        pass
