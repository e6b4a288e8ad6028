#!/usr/bin/env bash
# The update-rate-ratio sweeps (the calibrated Baxter's is the one the README quotes), in one go (made for the GPU machine):
#   bash benchmarks/ratio_sweeps.sh [OUT_ROOT]   (default results/)
# baxter-exp2-ideal (the ideal plant, where the committed sweep was made): 12 update
# periods x 5 payloads x 4 seeds; pendulum-friction: 12 periods x 3 Stribeck
# static-friction levels x 4 seeds. Each grid is one chunk, one program.
set -euo pipefail
root="${1:-results}"
for s in baxter-exp2-ideal pendulum-friction; do
  python -m nacjax sweep --scenario "$s" --grid "benchmarks/grids/${s%-ideal}-ratio.json" \
    --out "$root/sweep-$s" --chunk 256 --no-progress
done
