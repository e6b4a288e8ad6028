#!/usr/bin/env bash
# One GPU call: the batch set-up (benchmarks/batch_inputs.py, today's path against the
# per-rollout one) and nacjax bench's learning rollouts at large batches (5 s rollouts)
# with the threaded MuJoCo C baseline on the machine's cores.
#
#   benchmarks/gpu_inputs_and_rollouts.sh OUT
#
# Each part under its own time limit, so one that overruns leaves the others' files.
set -uo pipefail
out=${1:?usage: benchmarks/gpu_inputs_and_rollouts.sh OUT}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"
echo "== batch_inputs $(date -u +%H:%M:%S)"
timeout 200 python3 benchmarks/batch_inputs.py --batches 1024 4096 16384 --repeats 3 \
  --baseline-max 1024 --out "$out/batch_inputs.json"
echo "== rollouts $(date -u +%H:%M:%S)"
timeout 330 python3 -m nacjax bench --quick --sections rollouts baselines --batches 4096 16384 \
  --baseline-batch 256 --repeats 2 --out "$out/bench"
echo "== done $(date -u +%H:%M:%S)"
