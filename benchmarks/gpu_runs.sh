#!/usr/bin/env bash
# The GPU measurements of the performance and tuning work, in one call on one machine:
#
#   benchmarks/gpu_runs.sh OUT [inputs] [rollouts] [baselines] [experiments] [sweep]
#                              [profile] [tune] [tune-exp2] [baselines-quick] [compare]
#                              [compare-servo-100] [closed-loop] [experiments-tf32]
#                              [plant] [plant-skip] [rollouts-4096] [rollouts-4096-tf32]
#                              [exp1] [profile-B[-tf32][-untraced]] [baselines-B]
#                              [paper-B] [memory-paper-B] [exp2-update-options]
#                              [profile-paper-B] [exp2-update-tf32] [paper-precision-B]
#
# Default: inputs rollouts baselines (one call of under 10 minutes); then
# 'experiments sweep' in a second call.
#
# inputs:    building a batch's traced inputs at 1024, 4096 and 16384 rollouts, today's
#            batch_inputs against the per-rollout path at 1024 (benchmarks/batch_inputs.py)
# rollouts:  nacjax bench's learning rollouts (5 s, --quick) at batches 4096 and 16384
# baselines: the threaded MuJoCo C + NumPy baseline at batches 32, 64 and 128 on every
#            core (its best batch is the fastest of these; 1024 did not end in 120 s)
# experiments: baxter-exp1 and baxter-exp2 rerun with run.physics=mjx against the
#            committed CPU results (scripts/reproduce.py: largest difference per number)
# experiments-tf32: the same with the networks' float32 matrix products in TF32
#            (JAX_DEFAULT_MATMUL_PRECISION=tensorfloat32; nacjax's commands run full
#            float32, nacjax.precision)
# sweep:     the ratio sweep on the calibrated Baxter (benchmarks/grids/baxter-exp2-ratio.json,
#            240 points, the accelerator's default chunk), timed
# profile:   where the closed loop's time goes at batches 1024, 4096 and 16384
#            (benchmarks/closed_loop_profile.py, 5 s rollouts)
# tune:      one gradient of baxter-exp1's metric over Λ, K_s and P (15 numbers) for
#            64 trajectories, forward against reverse mode (studies/tuning/tune_modes.py)
# tune-exp2: baxter-exp2 compressed to 20 s (payload at 2 s, three slow updates at 7, 12
#            and 17 s) tuned over P, the slow update's learning rate and prox through the
#            updates, 16 training and 16 held-out trajectories, then a grid of about as many
#            rollouts (27 points)
# baselines-quick: the threaded baseline at batches 64, 256 and 1024 (the earlier part)
# compare:   nacjax compare on the example servo arm at 1 kHz (every method and condition)
# compare-servo-100: the servo arm at 100 Hz, the committed parts kept: the rows that
#            results/compare-servo-arm lacks (dmrac and the two ILCs), then every table
# closed-loop: nacjax train-closed-loop's cost: 10 iterations of the defaults (32 + 16
#            rollouts of 4 s), compile and seconds an iteration in report.json
# plant:     the plant alone at 4096 and 16384 rollouts, as shipped and with one MuJoCo
#            option changed at a time (benchmarks/plant_variants.py)
# plant-skip: the plant alone at 4096 and 16384, the batch skipping idle limit rows
#            (shipped) against every row built (every-row), one timed call each
# rollouts-4096: the rollouts part at 4096 alone; rollouts-4096-tf32 the same in TF32
# exp1:      the experiments part for baxter-exp1 alone
# profile-B: the profile part at batch B alone (traced); profile-B-tf32 the same with the
#            networks in TF32, untraced (what full float32 costs, part by part);
#            profile-B-untraced without the trace
# baselines-B: the threaded baseline at batch B alone
# paper-B:   nacjax bench's paper workload (baxter-exp2 as the paper runs it, 60 s
#            rollouts, two updates; nacjax.bench.workloads.PAPER_EXP2) at batch B, one
#            timed call after the warm-up, its device bytes beside it
# memory-paper-B: the paper workload's program at batch B compiled twice, in two fresh
#            processes sharing a new persistent cache (cold, then from the cache), with
#            XLA's memory plan (benchmarks/compile_memory.py); nothing is run
# profile-paper-B: closed_loop_profile.py --paper at batch B, one timed call a part, traced
# exp2-update-options: baxter-exp2 on MJX with the paper workload's update options
#            (update.eval_batch 256, update.rollouts_at_once 4096) against the committed
#            CPU results, per window (scripts/reproduce.py)
# exp2-update-tf32: the same with the update's products in TF32 (update.precision)
# paper-precision-B: the paper workload's program at batch B with and without updates
#            (closed_loop_profile.py --paper --loop-only), its update in full float32
#            and in TF32 (update.precision), one process each, one timed call a part
#
# Each part runs under its own time limit, so one that hangs leaves the others' files.
set -uo pipefail
out=${1:?usage: benchmarks/gpu_runs.sh OUT [parts...]}
shift
parts=${*:-inputs rollouts baselines}
mkdir -p "$out"
export PYTHONUNBUFFERED=1
python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"
for part in $parts; do
  echo "== $part $(date -u +%H:%M:%S)"
  case $part in
    inputs)
      timeout 200 python3 benchmarks/batch_inputs.py --batches 1024 4096 16384 --repeats 3 \
        --baseline-max 1024 --out "$out/batch_inputs.json" ;;
    rollouts)
      timeout 300 python3 -m nacjax bench --quick --sections rollouts --batches 4096 16384 \
        --repeats 2 --out "$out/rollouts" ;;
    baselines)
      for b in 32 64 128; do
        timeout 60 python3 -m nacjax bench --quick --sections baselines --baseline-batch "$b" \
          --repeats 1 --out "$out/baselines-$b"
      done ;;
    experiments)
      timeout 300 python3 scripts/reproduce.py --only baxter-exp1 baxter-exp2 \
        --set run.physics=mjx --out "$out/experiments-mjx" --keep "$out/experiments-mjx/metrics" ;;
    experiments-tf32)
      JAX_DEFAULT_MATMUL_PRECISION=tensorfloat32 timeout 300 python3 scripts/reproduce.py \
        --only baxter-exp1 baxter-exp2 --set run.physics=mjx --out "$out/experiments-mjx-tf32" \
        --keep "$out/experiments-mjx-tf32/metrics" ;;
    sweep)
      t=$SECONDS
      timeout 280 python3 -m nacjax sweep --scenario baxter-exp2 \
        --grid benchmarks/grids/baxter-exp2-ratio.json --out "$out/sweep" --no-progress
      echo "sweep wall $((SECONDS - t)) s" ;;
    profile)
      timeout 320 python3 benchmarks/closed_loop_profile.py --batches 1024 4096 16384 --quick \
        --repeats 2 --out "$out" ;;
    tune)
      timeout 200 python3 studies/tuning/tune_modes.py --scenario baxter-exp1 --params lam ks P \
        --set duration_s=5 --train 64 --repeats 3 --out "$out/tune_modes.json" ;;
    tune-exp2)
      sets=(duration_s=20 window_s=5 payload_s=2 adapt_on_s=2 collect_on_s=2 first_update_s=7
            slow_period_s=5 buffer_s=5)
      timeout 420 python3 studies/tuning/tune_vs_grid.py --scenario baxter-exp2 \
        --params P learning_rate prox "${sets[@]/#/--set=}" --iterations 20 --truncate-s 0.1 \
        --train 16 --heldout 16 --tune "$out/tune-exp2" --factors 0.3 1 3 \
        --out "$out/tune-vs-grid-exp2.json" ;;
    baselines-quick)
      for b in 64 256 1024; do
        timeout 200 python3 -m nacjax bench --quick --sections baselines --baseline-batch "$b" \
          --repeats 1 --out "$out/baselines-$b"
      done ;;
    compare)
      timeout 580 python3 -m nacjax compare --model assets/servo_arm.xml --network servo-arm \
        --set run.control_hz=1000 --out "$out/compare-servo-arm-1khz" ;;
    compare-servo-100)
      mkdir -p "$out/compare-servo-arm"
      cp -r results/compare-servo-arm/parts "$out/compare-servo-arm/"
      timeout 580 python3 -m nacjax compare --model assets/servo_arm.xml --network servo-arm \
        --out "$out/compare-servo-arm" --resume ;;
    closed-loop)
      timeout 400 python3 -m nacjax train-closed-loop --iterations 10 --patience 0 \
        --out "$out/closed-loop" --no-progress
      python3 -c "import json, sys; r = json.load(open(sys.argv[1])); print('closed-loop: compile', r['compile_s'], 's, per iteration', r['s_per_iteration'], 's')" \
        "$out/closed-loop/report.json" ;;
    plant)
      timeout 300 python3 benchmarks/plant_variants.py --batches 4096 16384 --repeats 2 \
        --out "$out/plant" ;;
    plant-skip)
      timeout 200 python3 benchmarks/plant_variants.py --batches 4096 16384 --repeats 1 \
        --variants every-row --out "$out/plant-skip" ;;
    rollouts-4096)
      timeout 120 python3 -m nacjax bench --quick --sections rollouts --batches 4096 \
        --repeats 2 --out "$out/rollouts-4096" ;;
    rollouts-4096-tf32)
      JAX_DEFAULT_MATMUL_PRECISION=tensorfloat32 timeout 120 python3 -m nacjax bench --quick \
        --sections rollouts --batches 4096 --repeats 2 --out "$out/rollouts-4096-tf32" ;;
    exp1)
      timeout 200 python3 scripts/reproduce.py --only baxter-exp1 --set run.physics=mjx \
        --out "$out/exp1-mjx" --keep "$out/exp1-mjx/metrics" ;;
    paper-[0-9]*)
      timeout 400 python3 -m nacjax bench --sections paper --batches "${part#paper-}" \
        --repeats 1 --physics mjx --out "$out/$part" ;;
    profile-paper-[0-9]*)
      timeout 500 python3 benchmarks/closed_loop_profile.py --paper \
        --batches "${part#profile-paper-}" --repeats 1 --out "$out/$part" ;;
    memory-paper-[0-9]*)
      timeout 400 python3 benchmarks/compile_memory.py --batches "${part#memory-paper-}" \
        --set "$(python3 -c 'import json; from nacjax.bench.workloads import PAPER_EXP2, PAPER_UPDATE; print(json.dumps({**PAPER_EXP2, **PAPER_UPDATE}))')" \
        --out "$out/$part.json" ;;
    exp2-update-options)
      timeout 400 python3 scripts/reproduce.py --only baxter-exp2 --set run.physics=mjx \
        --set update.eval_batch=256 --set update.rollouts_at_once=4096 \
        --out "$out/exp2-update-options" --keep "$out/exp2-update-options/metrics" ;;
    exp2-update-tf32)
      timeout 400 python3 scripts/reproduce.py --only baxter-exp2 --set run.physics=mjx \
        --set update.eval_batch=256 --set update.rollouts_at_once=4096 \
        --set update.precision=tensorfloat32 \
        --out "$out/exp2-update-tf32" --keep "$out/exp2-update-tf32/metrics" ;;
    paper-precision-[0-9]*)
      b=${part#paper-precision-}
      for p in highest tensorfloat32; do
        timeout 280 python3 benchmarks/closed_loop_profile.py --paper --loop-only \
          --batches "$b" --repeats 1 --set update.precision=$p --out "$out/$part-$p"
      done ;;
    baselines-[0-9]*)
      timeout 90 python3 -m nacjax bench --quick --sections baselines \
        --baseline-batch "${part#baselines-}" --repeats 1 --out "$out/$part" ;;
    profile-*)
      # profile-B[-tf32][-untraced]: batch B; -tf32 the networks in TF32; -untraced no
      # trace; from 16384 on, one timed call a part
      spec=${part#profile-}
      b=${spec%%-*}
      reps=2
      ((b >= 16384)) && reps=1
      args=(--batches "$b" --quick --repeats "$reps" --out "$out/profile-$spec")
      [[ $spec == *-untraced* || $spec == *-tf32* ]] && args+=(--trace-batches)
      precision=()
      [[ $spec == *-tf32* ]] && precision=(JAX_DEFAULT_MATMUL_PRECISION=tensorfloat32)
      env "${precision[@]}" timeout 300 python3 benchmarks/closed_loop_profile.py "${args[@]}" ;;
    *) echo "unknown part $part" >&2 ;;
  esac
done
echo "== done $(date -u +%H:%M:%S)"
