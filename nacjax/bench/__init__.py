"""The benchmark suite behind ``nacjax bench`` and its CPU baselines."""

from nacjax.bench.baselines import NumpyController, numpy_regressor, run_baseline
from nacjax.bench.suite import run_bench
from nacjax.bench.workloads import SHORT_EXP2

__all__ = ["SHORT_EXP2", "NumpyController", "numpy_regressor", "run_baseline", "run_bench"]
