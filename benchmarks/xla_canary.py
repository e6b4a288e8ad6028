"""Time jitted MJX kinematics of the 7-link Baxter arm on the CPU, for the installed
jaxlib, with nacjax's XLA:CPU workaround as this version gets it (see
``nacjax/_xla.py``): median of 20 calls after a warm-up; and whether this jaxlib still
miscompiles ``jit(vmap)`` of baxter-exp2's reference over its 12500 ticks (the largest
difference from ``lax.map``, rad; 2.3 on jaxlib 0.10.2; nacjax routes around it with
``references.at_times``).

    python benchmarks/xla_canary.py     # prints one JSON line

``tests/test_xla_canary.py`` asserts the same number stays under 1 ms;
``tests/test_references.py`` that the library's own path is right.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import sys

from nacjax import _xla, plants
from nacjax.bench.timing import kinematics_seconds


def long_vmap_error() -> float:
    """Largest difference between ``jit(vmap)`` and ``lax.map`` of baxter-exp2's
    reference over its ticks, rad."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from nacjax import experiments

    cfg = experiments.get_config("baxter-exp2")
    ref = cfg.make_reference(cfg.make_plant())
    t = jnp.arange(cfg.n_ticks, dtype=jnp.float32) / cfg.run.control_hz
    vmapped = jax.jit(jax.vmap(lambda x: ref(x).q))(t)
    mapped = jax.jit(lambda ts: jax.lax.map(lambda x: ref(x).q, ts))(t)
    return float(np.abs(np.asarray(vmapped) - np.asarray(mapped)).max())


def main() -> int:
    median = kinematics_seconds(plants.baxter(), repeats=20)
    print(
        json.dumps(
            {
                "jaxlib": importlib.metadata.version("jaxlib"),
                "mujoco": importlib.metadata.version("mujoco"),
                "python": sys.version.split()[0],
                "workaround_set": _xla.ENABLED,
                "xla_flags": os.environ.get("XLA_FLAGS", ""),
                "kinematics_median_us": median * 1e6,
                "long_reference_jit_vmap_error_rad": long_vmap_error(),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
