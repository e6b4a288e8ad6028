"""The shipped plants by name, for every command and config that takes ``--plant``: the
ideal Baxter (eq. 1), Baxter with the calibrated drive, the pendulum. Each entry takes
the control period (s)."""

from __future__ import annotations

from nacjax.plants.model import baxter, pendulum

PLANTS = {
    "baxter": lambda control_dt=0.01: baxter(control_dt),
    "baxter-rethink": lambda control_dt=0.01: baxter(control_dt, drive="rethink"),
    "pendulum": lambda control_dt=0.01: pendulum(control_dt),
}
