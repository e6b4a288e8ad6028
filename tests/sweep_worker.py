"""Run one small sweep in a fresh process (used by tests/test_sweep.py).

python tests/sweep_worker.py OUT [--devices N] [--process-id P --num-processes K --port PORT]
"""

import argparse
import os
import sys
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
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from sweep_cases import BASE, GRID  # noqa: E402

from nacjax.sweep import run_sweep  # noqa: E402

dist = None
if args.num_processes:
    dist = {
        "coordinator_address": f"localhost:{args.port}",
        "num_processes": args.num_processes,
        "process_id": args.process_id,
    }
run_sweep(
    "pendulum-friction",
    GRID,
    args.out,
    chunk=4,
    base_overrides=BASE,
    progress=False,
    distributed=dist,
)
