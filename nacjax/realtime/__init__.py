"""The two loops on a robot's clock.

* :mod:`~nacjax.realtime.wire`: the robot interface (``read() -> (t, q, q̇)``,
  ``write(θ_m)``) over UDP on loopback, and :func:`~nacjax.realtime.wire.sleep_until`.
* :mod:`~nacjax.realtime.sim_robot`: a simulated robot in its own process, stepping a
  scenario's plant in real time, with a watchdog.
* :mod:`~nacjax.realtime.runner`: the control loop at absolute deadlines, the buffer,
  the slow updates handed to :mod:`~nacjax.realtime.worker` and swapped in between ticks.
* :mod:`~nacjax.realtime.protocol`: ``nacjax realtime``, a scenario's protocol against
  the simulated robot beside the same runs offline, with the deadline statistics.
* :mod:`~nacjax.realtime.scheduling`: the cores, priorities and memory lock of the
  loop, the robot and the worker.
* :mod:`~nacjax.realtime.logfile`: logs written as the loop goes.
"""

from nacjax.realtime.logfile import LogWriter, read_log
from nacjax.realtime.protocol import run_realtime, systems_of
from nacjax.realtime.runner import ControlLoop
from nacjax.realtime.sim_robot import RobotSpec, serve
from nacjax.realtime.wire import RobotTimeout, UdpRobot, sleep_until

__all__ = [
    "ControlLoop",
    "LogWriter",
    "RobotSpec",
    "RobotTimeout",
    "UdpRobot",
    "read_log",
    "run_realtime",
    "serve",
    "sleep_until",
    "systems_of",
]
