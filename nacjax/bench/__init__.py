"""The benchmark suite behind ``nacjax bench`` and its CPU baselines."""

from nacjax.bench.baselines import NumpyController, numpy_regressor, run_baseline
from nacjax.bench.suite import SHORT_EXP2, run_bench

__all__ = ["SHORT_EXP2", "NumpyController", "numpy_regressor", "run_baseline", "run_bench"]
