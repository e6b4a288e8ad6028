"""Pytree helpers shared by the loops, the laws and the guards."""

import jax
import jax.numpy as jnp


def tree_where(cond, a, b):
    """``jnp.where(cond, x, y)`` leaf by leaf over two pytrees of one structure."""
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)
