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

from nacjax import _xla, plants
from nacjax.bench.timing import kinematics_seconds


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
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
