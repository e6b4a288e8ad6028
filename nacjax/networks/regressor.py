"""The regressor network ``Y`` and its linear output layer ``a`` (paper, Table I).

For ``n`` joints (MIMO), a DAG:

* ``h = FC(θ, θ̇₂)``: ``2n → width → width → n``, one scalar per joint;
* per joint ``i`` the channels ``[h_i, θ̇₁,ᵢ, θ̈_i]`` go through two 1×1 convolutions
  shared across joints, ``3 → conv_width → N``, giving ``Y ∈ R^{n×N}``;
* the output layer is one shared vector ``a ∈ R^N`` with no bias:
  ``θ_m,i = Y_i · a``.

For one joint (SISO, the pendulum) the four inputs go through fully connected
layers ``4 → width → width → N``, so ``Y ∈ R^{1×N}``.

Inputs are ``(θ̇₁, θ, θ̇₂, θ̈)``: in training all measured (``θ̇₁ = θ̇₂ = θ̇``); in
the controller ``θ̇₁ = θ̇_r``, ``θ̈ = θ̈_r`` and ``θ̇₂ = θ̇`` (paper eq. 3, 6). Each
input is normalised by fixed statistics held in the parameters (not trained).

Because the training data always have ``θ̇₁ = θ̇₂``, they fix only the *sum* of the
network's sensitivities to the two velocity slots; how an unconstrained network
splits it is arbitrary, and a split such as (−0.2, +0.21) turns into positive
feedback on ``s`` once the controller feeds ``θ̇₁ = θ̇ − s``. With
``symmetric_velocity`` (the default) ``Y`` is the average over exchanging the two
slots, ``½ (Y(θ̇₁, θ, θ̇₂, θ̈) + Y(θ̇₂, θ, θ̇₁, θ̈))``: identical on the training data,
and at ``θ̇₁ = θ̇₂`` each slot gets exactly half the sum.

The plant's inverse ``θ_m = θ + K⁻¹ (M θ̈ + C θ̇ + G)`` is mostly ``θ`` itself: on
a stiff series-elastic arm the dynamics part is a few hundredths of a radian
against joint ranges of radians, so a network that must rebuild ``θ`` through its
tanh layers spends its accuracy there. With ``position_feature`` the first column
of ``Y`` is ``θ`` itself (raw, not normalised; its entry of ``a`` starts at 1) and
the layers produce the other ``N − 1`` columns, which then only have to model the
dynamics part. ``Y`` stays a regressor linear in ``a``, as the adaptation law needs.

Parameters split cleanly into ``NetworkParams(regressor, a)``: the fast adaptation
touches only ``a``, the slow update only ``regressor``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import linen as nn
from flax import struct

ACTIVATIONS: dict[str, Callable] = {
    "tanh": jnp.tanh,
    "relu": nn.relu,
    "elu": nn.elu,
    "gelu": nn.gelu,
    "softplus": nn.softplus,
    "sigmoid": nn.sigmoid,
    "swish": nn.swish,
}


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Shape of the network (static). Defaults follow the paper's Table I.

    Attributes:
      n_joints: ``n``; 1 gives the SISO form.
      width: hidden width of the fully connected part (100).
      conv_width: hidden channels of the first 1×1 convolution (100).
      n_features: ``N``, columns of ``Y`` and length of ``a`` (200).
      activation: name in ``ACTIVATIONS`` (hidden layers and the last layer of ``Y``).
      symmetric_velocity: average ``Y`` over exchanging ``θ̇₁`` and ``θ̇₂`` (module
        docstring); costs a second forward pass.
      position_feature: the first column of ``Y`` is ``θ`` (module docstring).
    """

    n_joints: int = 7
    width: int = 100
    conv_width: int = 100
    n_features: int = 200
    activation: str = "tanh"
    symmetric_velocity: bool = True
    position_feature: bool = False

    @property
    def layer_features(self) -> int:
        """Columns of ``Y`` the layers produce (one fewer with ``position_feature``)."""
        return self.n_features - int(self.position_feature)

    def __post_init__(self):
        for name in ("n_joints", "width", "conv_width", "n_features"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"NetworkConfig.{name} must be an integer >= 1, got {v!r}")
        if self.position_feature and self.n_features < 2:
            raise ValueError("NetworkConfig.position_feature needs n_features >= 2")
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"NetworkConfig.activation must be one of {sorted(ACTIVATIONS)}, got {self.activation!r}"
            )


@struct.dataclass
class InputStats:
    """Per-input normalisation ``(x - mean) / std`` for ``(θ̇₁, θ, θ̇₂, θ̈)``, each ``(4, n)``."""

    mean: jnp.ndarray
    std: jnp.ndarray


@struct.dataclass
class NetworkParams:
    """``regressor``: weights of ``Y`` (flax params) and input stats; ``a``: ``(N,)``."""

    regressor: dict
    a: jnp.ndarray


class _MIMORegressor(nn.Module):
    config: NetworkConfig

    @nn.compact
    def __call__(self, x):  # x: (4, n) normalised inputs
        c, act = self.config, ACTIVATIONS[self.config.activation]
        qd1, q, qd2, qdd = x
        h = act(nn.Dense(c.width, name="fc1")(jnp.concatenate([q, qd2])))
        h = act(nn.Dense(c.width, name="fc2")(h))
        h = nn.Dense(c.n_joints, name="fc3")(h)
        ch = jnp.stack([h, qd1, qdd], axis=-1)  # (n, 3): a 1×1 conv is a Dense per joint
        ch = act(nn.Dense(c.conv_width, name="conv1")(ch))
        return act(nn.Dense(c.layer_features, name="conv2")(ch))  # (n, N)


class _SISORegressor(nn.Module):
    config: NetworkConfig

    @nn.compact
    def __call__(self, x):  # x: (4, 1)
        c, act = self.config, ACTIVATIONS[self.config.activation]
        h = act(nn.Dense(c.width, name="fc1")(x[:, 0]))
        h = act(nn.Dense(c.width, name="fc2")(h))
        return act(nn.Dense(c.layer_features, name="fc3")(h))[None, :]  # (1, N)


class RegressorNetwork:
    """The network as a pair of pure functions over :class:`NetworkParams`.

    Example::

        net = RegressorNetwork(NetworkConfig(n_joints=7))
        params = net.init(jax.random.PRNGKey(0))
        Y = net.regressor(params.regressor, qd_r, q, qd, qdd_r)   # (7, 200)
        theta_m = Y @ params.a
    """

    def __init__(self, config: NetworkConfig):
        self.config = config
        self.module = _SISORegressor(config) if config.n_joints == 1 else _MIMORegressor(config)

    def init(
        self, key: jax.Array, stats: InputStats | None = None, a_scale: float | None = None
    ) -> NetworkParams:
        n, big_n = self.config.n_joints, self.config.n_features
        k_w, k_a = jax.random.split(key)
        weights = self.module.init(k_w, jnp.zeros((4, n)))["params"]
        if stats is None:
            stats = InputStats(mean=jnp.zeros((4, n)), std=jnp.ones((4, n)))
        scale = (1.0 / big_n) ** 0.5 if a_scale is None else a_scale
        a = scale * jax.random.normal(k_a, (big_n,))
        if self.config.position_feature:
            a = a.at[0].set(1.0)
        return NetworkParams(regressor={"weights": weights, "stats": stats}, a=a)

    def regressor(self, regressor_params: dict, qd1, q, qd2, qdd) -> jnp.ndarray:
        """``Y(θ̇₁, θ, θ̇₂, θ̈)``, shape ``(n, N)``; inputs of shape ``(n,)``."""
        if not self.config.symmetric_velocity:
            return self._one_pass(regressor_params, qd1, q, qd2, qdd)
        # both orders in one batched pass
        stats = regressor_params["stats"]
        variables = {"params": regressor_params["weights"]}
        x = jnp.stack([jnp.stack([qd1, q, qd2, qdd]), jnp.stack([qd2, q, qd1, qdd])])
        x = (x - stats.mean) / stats.std
        y = jnp.mean(jax.vmap(lambda xi: self.module.apply(variables, xi))(x), axis=0)
        return self._with_position(y, q)

    def sample_regressor(self, regressor_params: dict, q, qd, qdd) -> jnp.ndarray:
        """``Y(θ̇, θ, θ̇, θ̈)``: a recorded sample, the measured velocity in both slots.

        Equal to ``regressor(regressor_params, qd, q, qd, qdd)``; exchanging two equal
        slots changes nothing, so the symmetric network needs one pass, not two (the
        slow update evaluates only such samples).
        """
        return self._one_pass(regressor_params, qd, q, qd, qdd)

    def _one_pass(self, regressor_params: dict, qd1, q, qd2, qdd) -> jnp.ndarray:
        stats = regressor_params["stats"]
        x = (jnp.stack([qd1, q, qd2, qdd]) - stats.mean) / stats.std
        y = self.module.apply({"params": regressor_params["weights"]}, x)
        return self._with_position(y, q)

    def _with_position(self, y, q):
        if self.config.position_feature:
            y = jnp.concatenate([jnp.asarray(q, y.dtype)[:, None], y], axis=1)
        return y

    def apply(self, params: NetworkParams, qd1, q, qd2, qdd) -> jnp.ndarray:
        """``θ_m = Y a``, shape ``(n,)``."""
        return self.regressor(params.regressor, qd1, q, qd2, qdd) @ params.a


def count_parameters(params: NetworkParams) -> dict[str, int]:
    """Number of trained scalars in the regressor and in ``a``."""
    w = sum(x.size for x in jax.tree_util.tree_leaves(params.regressor["weights"]))
    return {"regressor": int(w), "a": int(params.a.size)}
