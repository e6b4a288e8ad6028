"""Run the shared small sweep through the command line in a fresh process (used by
tests/test_sweep.py), so ``--distributed``, ``--heatmap`` and ``--set`` are the
user's path.

python tests/sweep_worker.py OUT [--devices N] [--process-id P --num-processes K --port PORT]
"""

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--devices", type=int, default=1)
ap.add_argument("--process-id", type=int)
ap.add_argument("--num-processes", type=int)
ap.add_argument("--port", type=int)
args = ap.parse_args()
if args.devices > 1:
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={args.devices}"
    )
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import jax  # noqa: E402
from sweep_cases import BASE, GRID  # noqa: E402

from nacjax.cli import main  # noqa: E402

jax.config.update("jax_compilation_cache_dir", str(HERE.parent / ".jax_cache"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)

grid = Path(tempfile.mkdtemp()) / "grid.json"
grid.write_text(json.dumps(GRID))
argv = ["sweep", "--scenario", "pendulum-friction", "--grid", str(grid), "--out", args.out]
argv += ["--chunk", "4", "--no-progress", "--heatmap", "slow_period_s", "amplitude"]
for k, v in BASE.items():
    argv += ["--set", f"{k}={v}"]
if args.num_processes:
    argv += ["--distributed", "--coordinator", f"localhost:{args.port}"]
    argv += ["--num-processes", str(args.num_processes), "--process-id", str(args.process_id)]
sys.exit(main(argv))
