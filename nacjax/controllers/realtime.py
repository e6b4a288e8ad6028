"""One controller tick as a real-time loop calls it: a lean call path.

A jitted ``Controller.step`` called with its pytrees pays for every leaf on every call
(the gains, the regressor's weights, the state, the measurement, the reference: some
twenty arrays), which on the CPU is as much as the arithmetic. :class:`RealtimeStep`
compiles the gains into the program as constants, keeps the controller state on the
device as one flat vector and the regressor's weights as another, and takes the
measurement, the reference and the adaptation switch as one vector: three arguments
in, two arrays out (the command, and the state with the tick's saturation flags and
fault bits). A slow update's weights go in with :meth:`RealtimeStep.set_regressor`:
a new flat vector of the same shape, so nothing compiles again and the loop swaps them
between two ticks. The arithmetic is ``Controller.step``'s own.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from nacjax._xla import jit
from nacjax.controllers.base import Controller, ControllerState, Reference


class RealtimeStep:
    """``theta_m = rt(q, qd, ref_q, ref_qd, ref_qdd)``: one tick, the state kept inside.

    Args:
      controller: a :class:`~nacjax.controllers.Controller` (``make_controller``).
      gains: its gains (compiled in).
      regressor: the regressor's parameters (see :meth:`set_regressor`).
      state: the starting :class:`~nacjax.controllers.ControllerState` (``controller.init``).
      adapt: whether ``â`` adapts on these ticks; ``None``: each call says so (its
        ``adapt`` argument, as a scenario's adaptation switches on at a time).

    """

    backend = "xla"

    def __init__(
        self, controller: Controller, gains, regressor, state: ControllerState, adapt=True
    ):
        self._controller, self._gains = controller, gains
        self._adapt = None if adapt is None else bool(adapt)
        leaves, self._treedef = jax.tree_util.tree_flatten(state)
        self._shapes = [np.shape(x) for x in leaves]
        if any(jnp.asarray(x).dtype != jnp.float32 for x in leaves):
            raise ValueError("RealtimeStep keeps float32 controller states only")
        self._n = int(np.shape(state.last_command)[0])
        self._size = sum(int(np.prod(x)) for x in self._shapes)
        self._carry = jnp.concatenate([self._pack(state), jnp.zeros(self._n + 1, jnp.float32)])
        flat, self._unravel = ravel_pytree(jax.tree_util.tree_map(jnp.asarray, regressor))
        # put as flat_regressor puts a swap's weights, so that the swap calls the same
        # compiled program (a placement of another kind would compile it again)
        self._weights = jax.device_put(np.asarray(flat))
        self._tick = self._compile()

    def _pack(self, state) -> jnp.ndarray:
        leaves = jax.tree_util.tree_leaves(state)
        return jnp.concatenate([jnp.ravel(jnp.asarray(x, jnp.float32)) for x in leaves])

    def _unpack(self, v) -> ControllerState:
        out, i = [], 0
        for shape in self._shapes:
            size = int(np.prod(shape))
            out.append(v[i : i + size].reshape(shape))
            i += size
        return jax.tree_util.tree_unflatten(self._treedef, out)

    def flat_regressor(self, regressor) -> jnp.ndarray:
        """``regressor``'s weights as the one vector the step takes, put on the device;
        refused if its shapes differ. Made on the host (NumPy), so it compiles nothing and
        a loop may call it between two ticks."""
        leaves = jax.tree_util.tree_leaves(regressor)
        flat = np.concatenate([np.ravel(np.asarray(x)) for x in leaves]) if leaves else None
        if flat is None or flat.shape != self._weights.shape or flat.dtype != self._weights.dtype:
            size, dtype = (0, None) if flat is None else (flat.size, flat.dtype)
            raise ValueError(
                f"the new regressor has {size} {dtype} numbers, the step "
                f"{self._weights.size} {self._weights.dtype}: not the same network"
            )
        return jax.block_until_ready(jax.device_put(flat))

    def set_regressor(self, regressor) -> None:
        """Use ``regressor``'s weights from the next tick on (a pytree, or the vector
        of :meth:`flat_regressor`); nothing compiles."""
        if isinstance(regressor, jax.Array) and regressor.shape == self._weights.shape:
            self._weights = regressor
        else:
            self._weights = self.flat_regressor(regressor)

    def _compile(self):
        n, ctrl, gains, adapt = self._n, self._controller, self._gains, self._adapt
        size, unravel = self._size, self._unravel

        def tick(carry, inputs, weights):
            q, qd, rq, rqd, rqdd = (inputs[i * n : (i + 1) * n] for i in range(5))
            on = inputs[5 * n] > 0 if adapt is None else adapt
            ref = Reference(q=rq, qd=rqd, qdd=rqdd)
            state = self._unpack(carry[:size])
            theta_m, new, info = ctrl.step(gains, unravel(weights), state, q, qd, ref, on)
            flags = jnp.concatenate([info.saturated, info.fault[None]]).astype(jnp.float32)
            return theta_m, jnp.concatenate([self._pack(new), flags])

        # jit's own call path (its C++ dispatch), not a lowered executable's; compiled
        # here, on a copy of the state, so the first tick does not wait for it
        fn = jit(tick, mjx=False)
        zeros = np.zeros(5 * n + 1, np.float32)
        jax.block_until_ready(fn(jnp.copy(self._carry), zeros, self._weights))
        return fn

    def __call__(self, q, qd, ref_q, ref_qd, ref_qdd, adapt=True) -> jnp.ndarray:
        """Motor positions ``θ_m`` ``(n,)`` for the measured ``q``, ``qd`` and the
        reference's position, velocity and acceleration (each ``(n,)``); ``adapt``:
        whether ``â`` adapts on this tick (where the step was made with ``adapt=None``)."""
        inputs = np.concatenate([q, qd, ref_q, ref_qd, ref_qdd, [float(adapt)]], dtype=np.float32)
        if inputs.shape != (5 * self._n + 1,):
            raise ValueError(
                f"q, qd and the reference must each have shape ({self._n},), "
                f"got {[np.shape(x) for x in (q, qd, ref_q, ref_qd, ref_qdd)]}"
            )
        theta_m, self._carry = self._tick(self._carry, inputs, self._weights)
        return theta_m

    @property
    def saturated(self) -> np.ndarray:
        """The last tick's saturation flags ``(n,)``."""
        return np.asarray(self._carry[-self._n - 1 : -1]) > 0

    @property
    def fault(self) -> int:
        """The last tick's fault bits (0 when all was well)."""
        return int(self._carry[-1])

    @property
    def state(self) -> ControllerState:
        """The controller state after the last tick."""
        return self._unpack(self._carry[: self._size])

    def host_state(self) -> ControllerState:
        """The same, as NumPy arrays unpacked on the host (nothing compiles: for a loop
        between two ticks)."""
        return self._unpack(np.asarray(self._carry)[: self._size])
