"""What to say when a program does not fit the device's memory: XLA's
``RESOURCE_EXHAUSTED`` turned into one line that names the allocation and the settings
that bound a run's memory (:func:`out_of_memory`), for the command line."""

from __future__ import annotations

import re

import jax

# the settings measured to bound the learning program's memory: 16384 rollouts of the
# paper's workload in 33.3 GB on one 80 GB H100 with these
# (benchmarks/results/2026-12-25-NVIDIA-H100-paper-workload)
BOUNDED = "--set update.eval_batch=256 --set update.rollouts_at_once=4096"


def is_out_of_memory(err: BaseException) -> bool:
    """Whether ``err`` is XLA's out-of-memory error."""
    return isinstance(err, jax.errors.JaxRuntimeError) and "RESOURCE_EXHAUSTED" in str(err)


def _asked(text: str) -> str:
    m = re.search(r"allocate\s+([0-9.]+)\s*(bytes|[KMGT]i?B)", text)
    if not m:
        return ""
    size, unit = float(m.group(1)), m.group(2)
    if unit == "bytes":
        size, unit = size / 2**30, "GiB"
    return f" (one allocation of {size:.2f} {unit})"


def out_of_memory(err: BaseException) -> str:
    """One line on ``err`` (:func:`is_out_of_memory`): what was asked for and what to
    change."""
    device = jax.devices()[0]
    return (
        f"the program does not fit the memory of {device.device_kind}{_asked(str(err))}. "
        "Run fewer rollouts at once (a sweep: --chunk N; a benchmark: smaller --batches), "
        f"and bound the slow update's memory: {BOUNDED}"
    )
