"""One controller tick as a real-time loop calls it: a lean call path.

A jitted ``Controller.step`` called with its pytrees pays for every leaf on every call
(the gains, the regressor's weights, the state, the measurement, the reference: some
twenty arrays), which on the CPU is as much as the arithmetic. :class:`RealtimeStep`
compiles the gains and the regressor's weights into the program as constants, keeps
the controller state on the device as one flat vector, and takes the measurement and
the reference as one vector: two arguments in, two arrays out (the command, and the
state with the tick's saturation flags and fault bits). A slow update swaps
the weights with :meth:`RealtimeStep.set_regressor` (a recompile, off the control
thread's hot path; about a second). The arithmetic is ``Controller.step``'s own
(``benchmarks/control_step.py`` times both and checks they agree).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from nacjax._xla import jit
from nacjax.controllers.base import Controller, ControllerState, Reference


class RealtimeStep:
    """``theta_m = rt(q, qd, ref_q, ref_qd, ref_qdd)``: one tick, the state kept inside.

    Args:
      controller: a :class:`~nacjax.controllers.Controller` (``make_controller``).
      gains: its gains (compiled in).
      regressor: the regressor's parameters (compiled in; see :meth:`set_regressor`).
      state: the starting :class:`~nacjax.controllers.ControllerState` (``controller.init``).
      adapt: whether ``â`` adapts on these ticks.

    """

    def __init__(
        self, controller: Controller, gains, regressor, state: ControllerState, adapt=True
    ):
        self._controller, self._gains, self._adapt = controller, gains, bool(adapt)
        leaves, self._treedef = jax.tree_util.tree_flatten(state)
        self._shapes = [np.shape(x) for x in leaves]
        if any(jnp.asarray(x).dtype != jnp.float32 for x in leaves):
            raise ValueError("RealtimeStep keeps float32 controller states only")
        self._n = int(np.shape(state.last_command)[0])
        self._size = sum(int(np.prod(x)) for x in self._shapes)
        self._carry = jnp.concatenate([self._pack(state), jnp.zeros(self._n + 1, jnp.float32)])
        self.set_regressor(regressor)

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

    def set_regressor(self, regressor) -> None:
        """Compile a new step with ``regressor``'s weights (after a slow update)."""
        n, ctrl, gains, adapt = self._n, self._controller, self._gains, self._adapt
        weights = jax.tree_util.tree_map(jnp.asarray, regressor)
        size = self._size

        def tick(carry, inputs):
            q, qd, rq, rqd, rqdd = (inputs[i * n : (i + 1) * n] for i in range(5))
            ref = Reference(q=rq, qd=rqd, qdd=rqdd)
            state = self._unpack(carry[:size])
            theta_m, new, info = ctrl.step(gains, weights, state, q, qd, ref, adapt)
            flags = jnp.concatenate([info.saturated, info.fault[None]]).astype(jnp.float32)
            return theta_m, jnp.concatenate([self._pack(new), flags])

        # jit's own call path (its C++ dispatch), not a lowered executable's; compiled
        # here, on a copy of the state, so the next tick does not wait for it
        self._tick = jit(tick, mjx=False)
        jax.block_until_ready(self._tick(jnp.copy(self._carry), np.zeros(5 * n, np.float32)))

    def __call__(self, q, qd, ref_q, ref_qd, ref_qdd) -> jnp.ndarray:
        """Motor positions ``θ_m`` ``(n,)`` for the measured ``q``, ``qd`` and the
        reference's position, velocity and acceleration (each ``(n,)``)."""
        inputs = np.concatenate([q, qd, ref_q, ref_qd, ref_qdd], dtype=np.float32)
        if inputs.shape != (5 * self._n,):
            raise ValueError(
                f"q, qd and the reference must each have shape ({self._n},), "
                f"got {[np.shape(x) for x in (q, qd, ref_q, ref_qd, ref_qdd)]}"
            )
        theta_m, self._carry = self._tick(self._carry, inputs)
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
