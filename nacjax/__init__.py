"""nacjax: neural adaptive trajectory tracking of flexible-joint robots, in JAX and MJX.

Submodules: ``plants`` (MJX flexible-joint plants), ``networks`` (the regressor
network), ``controllers`` (PD, neural adaptive, the one-step API), ``adaptation``
(laws for ``â``), ``references``, ``rollout`` (the fast loop), ``online_rollout``
(the slow loop), ``learning`` (data, training, online updates), ``checkpoint``,
``metrics``.
"""

from nacjax import (
    _xla,  # noqa: F401  (sets the XLA:CPU workaround before JAX starts)
    adaptation,
    controllers,
    networks,
    plants,
    references,
    rollout,
)
from nacjax._xla import jit

__version__ = "0.1.0"

__all__ = ["adaptation", "controllers", "jit", "networks", "plants", "references", "rollout"]
