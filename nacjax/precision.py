"""Float32 matrix products: full float32 for physics always, for everything else in
nacjax's commands.

XLA's GPU default computes float32 matrix products in TF32 (10 mantissa bits): fast
for networks, but a relative error of about 1e-3 per product. In the dynamics (mass
matrix, its factorisation, the constraint solver, inverse dynamics) it moved baxter-exp1
and baxter-exp2 on an H200 by up to 2.6 % against the CPU; with the physics in full
float32 by up to 2.2 %, and with every product in full float32 by 0.03 %
(``benchmarks/results/2026-12-24-NVIDIA-H200-gpu-runs/``). The CPU computes every
precision in float32 alike, so none of this changes a CPU result.

* :func:`full_precision` traces a function's products at :data:`PHYSICS_PRECISION`
  (the plant's step and reset, the exact model, the rigid-body regressor).
* :func:`full_float32_by_default` sets the process's default to full float32, for
  the command line and the scripts, unless ``JAX_DEFAULT_MATMUL_PRECISION`` says
  otherwise (``tensorfloat32``: the faster, less exact networks). A library user's
  own programs keep JAX's default.
"""

from __future__ import annotations

import functools
import os
import sys

__all__ = ["PHYSICS_PRECISION", "full_float32_by_default", "full_precision"]

ENV = "JAX_DEFAULT_MATMUL_PRECISION"
# the precision physics is traced with; a benchmark may set it before tracing to time
# XLA's default ("default")
PHYSICS_PRECISION = "highest"


def full_precision(fn):
    """``fn`` traced with float32 matrix products at :data:`PHYSICS_PRECISION`."""

    @functools.wraps(fn)
    def traced(*args, **kwargs):
        import jax

        with jax.default_matmul_precision(PHYSICS_PRECISION):
            return fn(*args, **kwargs)

    return traced


def full_float32_by_default() -> str:
    """Make full float32 this process's default for float32 matrix products unless
    ``JAX_DEFAULT_MATMUL_PRECISION`` is set; returns the precision in force.

    Sets the variable (JAX reads it when first imported, and child processes inherit
    it), and JAX's config where JAX is already imported; imports nothing itself."""
    if os.environ.get(ENV):
        return os.environ[ENV]
    os.environ[ENV] = "highest"
    if "jax" in sys.modules:
        sys.modules["jax"].config.update("jax_default_matmul_precision", "highest")
    return "highest"
