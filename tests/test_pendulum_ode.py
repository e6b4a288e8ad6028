"""The MJX pendulum against an independent ODE integration of the paper's eq. (1).

With the motor position perfectly tracked, eq. (1) for one link is

    I θ̈ + m g l_c sin θ − τ_f(θ̇) = k_p (θ_m − θ),

integrated here by scipy's RK45 at tight tolerances, with θ_m held constant over
each control tick as the plant does. Parameters are those documented in
``assets/pendulum.xml`` (not read from the model).
"""

import jax.numpy as jnp
import numpy as np
import pytest
from reference import friction_np
from scipy.integrate import solve_ivp

from nacjax import plants

MASS, L_C, G = 1.0, 0.25, 9.81
INERTIA = MASS * 0.5**2 / 12 + MASS * L_C**2
K_P = 50.0

# MuJoCo integrates with a first-order (semi-implicit Euler) step of 0.5 ms, so the
# trajectory differs from the exact ODE solution by O(dt): measured 4.7-5.4e-3 rad
# over 2 s of a 1.2 rad multisine, for each friction model. The convergence test below shows that the gap is
# the integrator's (it shrinks ~10x at a 10x smaller step), not a modelling error.
TOL = 1e-2


def _commands(n_ticks, dt):
    t = np.arange(n_ticks) * dt
    return 0.8 * np.sin(2 * np.pi * 0.7 * t) + 0.4 * np.sin(2 * np.pi * 1.9 * t + 1.0)


def ode_reference(commands, dt, friction):
    def rhs(_, x, u):
        th, thd = x
        tau = K_P * (u - th) - MASS * G * L_C * np.sin(th) + friction_np(thd, *friction)
        return [thd, tau / INERTIA]

    x, out = np.zeros(2), []
    for u in commands:
        sol = solve_ivp(rhs, (0, dt), x, args=(u,), rtol=1e-10, atol=1e-12, method="RK45")
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


FRICTIONS = {
    "none": (0.0, 0.0, 0.0, 1.0, 0.01),
    "viscous_coulomb": (0.15, 0.3, 0.3, 1.0, 0.01),
    "stribeck": (0.15, 0.3, 0.8, 0.2, 0.01),
}


def _mjx(pendulum, rollout_fn, commands, f):
    v = plants.nominal(pendulum, friction_before=plants.stribeck(1, *f))
    _, meas = rollout_fn(v, plants.reset(pendulum), jnp.asarray(commands)[:, None])
    return np.asarray(meas.q)[:, 0]


@pytest.mark.parametrize("name", list(FRICTIONS))
def test_pendulum_matches_ode(pendulum, pendulum_rollout, name):
    f = FRICTIONS[name]
    cmd = _commands(200, pendulum.control_dt)
    q = _mjx(pendulum, pendulum_rollout, cmd, f)
    ref = ode_reference(cmd, pendulum.control_dt, f)[:, 0]
    assert np.abs(q - ref).max() < TOL
    assert np.abs(ref).max() > 0.5  # it swung


def test_friction_models_differ_as_predicted(pendulum, pendulum_rollout):
    """The three friction models give trajectories as far apart as the ODE says.

    The integrator's error is common to both runs, so the difference between two
    friction models is resolved far better than TOL: within 15 % of its size.
    """
    cmd = _commands(200, pendulum.control_dt)
    for a, b in [("none", "viscous_coulomb"), ("viscous_coulomb", "stribeck")]:
        gap_mjx = _mjx(pendulum, pendulum_rollout, cmd, FRICTIONS[a]) - _mjx(
            pendulum, pendulum_rollout, cmd, FRICTIONS[b]
        )
        gap_ode = (
            ode_reference(cmd, 0.01, FRICTIONS[a])[:, 0]
            - ode_reference(cmd, 0.01, FRICTIONS[b])[:, 0]
        )
        assert np.abs(gap_ode).max() > 1e-3
        assert np.abs(gap_mjx - gap_ode).max() < 0.15 * np.abs(gap_ode).max()


def test_gap_to_ode_is_the_integrators(tmp_path):
    """At a 10x smaller physics step the gap to the ODE shrinks about 10x (first order)."""
    import re

    from nacjax.plants import asset_path

    xml = asset_path("pendulum.xml").read_text()
    fine = tmp_path / "pendulum_fine.xml"
    fine.write_text(re.sub(r'timestep="0.0005"', 'timestep="0.00005"', xml))
    f = FRICTIONS["viscous_coulomb"]
    cmd = _commands(100, 0.01)
    ref = ode_reference(cmd, 0.01, f)[:, 0]
    errs = []
    for path in (asset_path("pendulum.xml"), fine):
        p = plants.load_plant(path)
        v = plants.nominal(p, friction_before=plants.stribeck(1, *f))
        _, meas = plants.rollout(p, v, plants.reset(p), jnp.asarray(cmd)[:, None])
        errs.append(np.abs(np.asarray(meas.q)[:, 0] - ref).max())
    assert errs[1] < errs[0] / 5
