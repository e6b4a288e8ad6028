"""Pytree helpers shared by the loops, the laws and the guards."""

import jax
import jax.numpy as jnp


def tree_where(cond, a, b):
    """``jnp.where(cond, x, y)`` leaf by leaf over two pytrees of one structure."""
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def safe_norm(tree) -> jnp.ndarray:
    """The global 2-norm of a pytree (an array is one), with gradient 0 at 0.

    ``jnp.linalg.norm`` has an infinite derivative at 0, and reverse mode turns even a
    zero cotangent through it into NaN (``0 · ∞``): a norm that is logged, not used,
    would spoil every gradient of the closed loop. Same values as the plain norm.
    """
    sq = sum(jnp.sum(jnp.square(leaf)) for leaf in jax.tree_util.tree_leaves(tree))
    positive = sq > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)
