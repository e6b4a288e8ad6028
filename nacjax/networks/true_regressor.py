"""Analytic regressors of known plants, for checking the theory.

Rigid pendulum under the outer-loop model (paper eq. 2-3), with viscous friction
``b``: ``I θ̈ + b θ̇ + m g l_c sin θ + k_p θ = k_p θ_m``. Dividing by ``k_p`` and
writing it at the reference signals of the controller,

    Y(θ̇_r, θ, θ̇, θ̈_r) = [θ̈_r, sin θ, θ, θ̇_r],   a = [I, m g l_c, k_p, b] / k_p.

(The viscous term is split as ``b θ̇ = b θ̇_r + b s``; the ``b s`` part is
dissipative, so the Lyapunov argument holds with it.) It has the same call
signature as :class:`~nacjax.networks.RegressorNetwork`.
"""

from __future__ import annotations

import jax.numpy as jnp

from nacjax.networks.regressor import NetworkParams


class _PendulumRegressor:
    n_features = 4

    def regressor(self, regressor_params, qd1, q, qd2, qdd):
        del regressor_params, qd2
        return jnp.stack([qdd, jnp.sin(q), q, qd1], axis=-1)  # (1, 4)

    def apply(self, params: NetworkParams, qd1, q, qd2, qdd):
        return self.regressor(params.regressor, qd1, q, qd2, qdd) @ params.a


def pendulum_true_regressor(
    inertia: float,
    mass: float,
    com: float,
    stiffness: float,
    viscous: float = 0.0,
    gravity: float = 9.81,
):
    """(network, params) of the exact pendulum regressor and its true ``a``."""
    a = jnp.array([inertia, mass * gravity * com, stiffness, viscous]) / stiffness
    return _PendulumRegressor(), NetworkParams(regressor={}, a=a)
