"""nacjax: neural adaptive trajectory tracking of flexible-joint robots, in JAX and MJX.

Submodules, named for the paper's parts: ``plants`` (MJX flexible-joint plants:
model, step, drive, friction, variations), ``networks`` (the regressor ``Y`` and
output layer ``a``), ``controllers`` (PD, neural adaptive, the one-step API),
``adaptation`` (laws for ``â``), ``loops`` (the fast loop and the slow loop with its
buffer and slow update), ``references``; then ``training`` (offline: excitation,
data, training), ``experiments`` (the paper's scenarios), ``sweep``, ``tuning``
(gains by gradient), ``identification`` (plant parameters from a log), ``bench``,
``checkpoint``, ``metrics``.
"""

import importlib

from nacjax import _xla  # noqa: F401  (sets the XLA:CPU workaround before JAX starts)
from nacjax._xla import jit

__version__ = "0.1.0"

__all__ = ["adaptation", "controllers", "jit", "loops", "networks", "plants", "references"]


def __getattr__(name: str):
    """Submodules load on first use (``nacjax.plants``), so that ``import nacjax`` and
    the command line start without JAX."""
    if name in __all__:
        return importlib.import_module(f"nacjax.{name}")
    raise AttributeError(f"module 'nacjax' has no attribute {name!r}")
