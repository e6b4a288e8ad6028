"""nacjax: neural adaptive trajectory tracking of flexible-joint robots, in JAX and MJX."""

from nacjax import (
    _xla,  # noqa: F401  (sets the XLA:CPU workaround before JAX starts)
    plants,
)
from nacjax._xla import jit

__version__ = "0.1.0"

__all__ = ["jit", "plants"]
