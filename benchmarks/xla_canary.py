"""Time jitted MJX kinematics of the 7-link Baxter arm on the CPU, for the installed
jaxlib, with nacjax's XLA:CPU workaround as this version gets it (see
``nacjax/_xla.py``): median of 20 calls after a warm-up.

    python benchmarks/xla_canary.py     # prints one JSON line

``tests/test_xla_canary.py`` asserts the same number stays under 1 ms.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import nacjax  # noqa: E402
from nacjax import _xla, plants  # noqa: E402
from nacjax._mjx import mjx  # noqa: E402


def main() -> int:
    model = plants.baxter().model
    data = mjx.make_data(model)
    fn = nacjax.jit(lambda q: mjx.kinematics(model, data.replace(qpos=q)).xpos)
    q = jnp.full(7, 0.1)
    jax.block_until_ready(fn(q))
    times = []
    for _ in range(20):
        t = time.perf_counter()
        jax.block_until_ready(fn(q))
        times.append(time.perf_counter() - t)
    print(
        json.dumps(
            {
                "jaxlib": importlib.metadata.version("jaxlib"),
                "mujoco": importlib.metadata.version("mujoco"),
                "python": sys.version.split()[0],
                "workaround_set": _xla.ENABLED,
                "xla_flags": os.environ.get("XLA_FLAGS", ""),
                "kinematics_median_us": float(np.median(times) * 1e6),
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
