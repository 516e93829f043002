#!/usr/bin/env bash
# Every training and evaluation run of the reduced-budget reproduction, as they were run (one process per core;
# OMP_NUM_THREADS=1 matters: two torch threads per process on 2 shared cores made every run ~4x slower).
# Runs write into benchmarks/results/learning/<study>/seed_<k>/ and resume with --resume; add seeds to extend.
# Then ./report.sh rebuilds the figures and tables. Expect ~25 min per E-DSAC run of 100k env steps on one core.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-$PWD/.venv/bin/python}  # absolute: some steps run from inside $L
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 SDL_VIDEODRIVER=dummy
L=benchmarks/results/learning
SEEDS=${SEEDS:-0 1 2}

# 1. Returns (paper Fig. 4): E-DSAC (M in [1, N]), E-DSAC (M = 6), DSAC on the fixed-permutation state, 100k env steps.
for s in $SEEDS; do
  $PY benchmarks/learning.py run --out $L/edsac_v1 --seed "$s" --steps 100000
  $PY benchmarks/learning.py run --out $L/edsac_m6 --algo edsac_m6 --seed "$s" --steps 100000
  $PY benchmarks/learning.py run --out $L/dsac_fp --algo dsac --seed "$s" --steps 100000
done
# 2. Encoding versions (paper appendix): E-SAC, E-TD3, E-DDPG, 50k env steps (compared with E-DSAC at 50k).
for a in esac etd3 eddpg; do
  for s in ${PRESET_SEEDS:-0}; do $PY benchmarks/learning.py run --out $L/$a --algo $a --seed "$s" --steps 50000; done
done
# (The disturbances of the two evaluate commands with --disturbance-policy-speed ran at the policy's own highway speed,
# the only mode before the paper's 20 km/h lateral-only conditions became the default; see section 4 below.)
# 3./4. Driving behaviour and steering disturbances (paper Sec. IV-D, Experiment 2): the final E-DSAC and DSAC
# policies (each the best final fixed-seed return of its seeds: E-DSAC seed 2, DSAC seed 1), the rule-based drivers.
B=studies/paper_reproduction/behaviour
# The E-DSAC seed-2 model at 100k env steps is the bundled checkpoint as of commit c96c9aa (its seed folder went on to 200k).
V1=$(mktemp -d)/edsac_v1_seed2_100k.zip
git show c96c9aa:models/edsac_highway/model.zip > "$V1"
$PY -m sb3_edsac evaluate --policy edsac="$V1" --policy dsac=$L/dsac_fp/seed_1/model.zip \
  --policy rule --episodes 100 --duration 100 --disturbance --disturbance-seeds 5 --disturbance-policy-speed --video none --out $B/highway
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy edsac="$V1" --policy rule \
  --episodes 100 --duration 100 --video none --out $B/sumo
# The checkpoint bundled from the second to the ninth session (5-step, seed 0, 100k), the "checkpoint" of the commands
# below; models/edsac_highway/ holds the tenth session's since.
CKPT100=$(mktemp -d)/edsac_nstep5_seed0_100k.zip
git show bc2d8a9:models/edsac_highway/model.zip > "$CKPT100"
# The learning benchmark's n-step knob (5-step returns, the bundled checkpoint since): the same protocol.
for s in ${SEEDS} 3; do $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5 --seed "$s" --steps 100000 --n-steps 5; done
for s in $SEEDS; do $PY benchmarks/learning.py run --out $L/dsac_fp_nstep5 --algo dsac --seed "$s" --steps 100000 --n-steps 5; done
$PY -m sb3_edsac evaluate --policy edsac_n5_s0=$L/edsac_v1_nstep5/seed_0/model.zip \
  --policy edsac_n5_s1=$L/edsac_v1_nstep5/seed_1/model.zip --episodes 100 --duration 100 --disturbance \
  --disturbance-seeds 5 --disturbance-policy-speed --video none --out $B/highway_nstep5
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy edsac_n5=$CKPT100 --policy rule \
  --episodes 100 --duration 100 --video none --out $B/sumo_nstep5

# --- Second session: the zoo path, more seeds, the paper's disturbance conditions -----------------------------------
# The bundled checkpoint through the project's own zoo command (bit-identical to edsac_v1_nstep5 seed 0), bundled:
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml --seed 0 \
  --fixed-seed-eval 5000 -f benchmarks/results/zoo --verbose 0
$PY -m sb3_edsac bundle benchmarks/results/zoo/edsac/edsac-Highway-v0_1 --to models/edsac_highway \
  --notes studies/paper_reproduction/checkpoint_notes.md
# Encoding versions: seeds 1 and 2 next to seed 0 (same one-step settings, 50k env steps).
for a in esac etd3 eddpg; do
  for s in 1 2; do $PY benchmarks/learning.py run --out $L/$a --algo $a --seed "$s" --steps 50000; done
done
# 5 seeds of E-DSAC and DSAC at 5-step returns; E-DSAC (M = 6) at 5-step returns through the grid (one run at a time).
$PY benchmarks/learning.py run --out $L/edsac_v1_nstep5 --seed 4 --steps 100000 --n-steps 5
for s in 3 4; do $PY benchmarks/learning.py run --out $L/dsac_fp_nstep5 --algo dsac --seed "$s" --steps 100000 --n-steps 5; done
$PY -m sb3_edsac grid --algos edsac_m6 --envs edsac/Highway-v0 --seeds 0 1 2 --conf-dir zoo_configs/reduced_budget \
  -f benchmarks/results/grid_nstep5 --num-cpus 1 -- --fixed-seed-eval 5000 --verbose 0
# (The second session's disturbance run on the highway's lane limits was redone in the third session, below.)
# A fourth seed of the one-step comparison (E-DSAC and DSAC on U_FP).
$PY benchmarks/learning.py run --out $L/edsac_v1 --seed 3 --steps 100000
$PY benchmarks/learning.py run --out $L/dsac_fp --algo dsac --seed 3 --steps 100000
# Learning-benchmark knobs of the second session (BENCHMARKS.md): n = 10, and train_freq 2 at n = 5 with its protocol.
for s in 0 1; do $PY benchmarks/learning.py run --out $L/edsac_v1_nstep10 --seed "$s" --steps 100000 --n-steps 10; done
for s in 0 1 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_tf2 --seed "$s" --steps 100000 --n-steps 5 --train-freq 2
done
$PY -m sb3_edsac evaluate --policy edsac_tf2_s0=$L/edsac_v1_nstep5_tf2/seed_0/model.zip \
  --policy edsac_tf2_s1=$L/edsac_v1_nstep5_tf2/seed_1/model.zip --episodes 100 --duration 100 --video none \
  --out $B/highway_nstep5_tf2
# A fifth seed of the one-step comparison, a third of one-step M = 6, a fourth 5-step M = 6 (the grid skips 0-2).
$PY benchmarks/learning.py run --out $L/edsac_v1 --seed 4 --steps 100000
$PY benchmarks/learning.py run --out $L/dsac_fp --algo dsac --seed 4 --steps 100000
$PY benchmarks/learning.py run --out $L/edsac_m6 --algo edsac_m6 --seed 2 --steps 100000
$PY -m sb3_edsac grid --algos edsac_m6 --envs edsac/Highway-v0 --seeds 0 1 2 3 --conf-dir zoo_configs/reduced_budget \
  -f benchmarks/results/grid_nstep5 --num-cpus 1 -- --fixed-seed-eval 5000 --verbose 0
# --- Third session ---------------------------------------------------------------------------------------------------
# Five seeds of both M = 6 settings: 5-step seed 4 through the grid (0-3 skipped), one-step seeds 3 and 4.
$PY -m sb3_edsac grid --algos edsac_m6 --envs edsac/Highway-v0 --seeds 0 1 2 3 4 --conf-dir zoo_configs/reduced_budget \
  -f benchmarks/results/grid_nstep5 --num-cpus 1 -- --fixed-seed-eval 5000 --verbose 0
for s in 3 4; do $PY benchmarks/learning.py run --out $L/edsac_m6 --algo edsac_m6 --seed "$s" --steps 100000; done
# The encoding versions to 100k env steps: each 50k run resumed (model, replay buffer grown to 100k, evaluations go on).
for s in 0 1 2; do for a in eddpg esac etd3; do
  $PY benchmarks/learning.py run --out $L/$a --algo $a --seed "$s" --steps 100000 --resume
done; done
# Learning-benchmark knobs at n = 5 (BENCHMARKS.md), 3 seeds each: twice as many training starts in the rightmost lane,
# a cosine decay of every rate to a tenth, a higher target entropy (-1 instead of -dim(action) = -2), and a
# longer horizon (gamma 0.995 instead of Table II's 0.99).
for s in 0 1 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_lane0x2 --seed "$s" --steps 100000 --n-steps 5 --start-lane-weights 2 1 1 1
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_lrcos --seed "$s" --steps 100000 --n-steps 5 --lr cos_3e-4_3e-5
done
for s in 0 1 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_te1 --seed "$s" --steps 100000 --n-steps 5 --target-entropy -1
done
for s in 0 1 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_g995 --seed "$s" --steps 100000 --n-steps 5 --gamma 0.995
done
# The behaviour protocol of the rightmost-lane-weighted policies.
$PY -m sb3_edsac evaluate --policy lane0x2_s0=$L/edsac_v1_nstep5_lane0x2/seed_0/model.zip \
  --policy lane0x2_s1=$L/edsac_v1_nstep5_lane0x2/seed_1/model.zip --policy lane0x2_s2=$L/edsac_v1_nstep5_lane0x2/seed_2/model.zip \
  --episodes 100 --duration 100 --video none --out $B/highway_nstep5_lane0x2
# Steering disturbances on the test road (the default now: 20 km/h held, every lane's limits 10-30 km/h, traffic at
# those speeds), and with the highway's lane limits (60-120 km/h) for comparison. edsac_lateral20 is E-DSAC trained
# for 30k env steps at the test conditions (lateral control only at 20 km/h, lateral_only_20kmh.json).
CFG=$(tr -d '\n' < studies/paper_reproduction/lateral_only_20kmh.json)
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 30000 \
  --seed 0 --env-kwargs "config:$CFG" -f benchmarks/results/zoo_lateral20 --eval-freq 0 --verbose 0
$PY -m sb3_edsac evaluate --policy edsac=$CKPT100 --policy dsac=$L/dsac_fp_nstep5/seed_2/model.zip \
  --policy edsac_lateral20=benchmarks/results/zoo_lateral20/edsac/edsac-Highway-v0_1/edsac-Highway-v0.zip --policy rule \
  --episodes 1 --duration 10 --disturbance --disturbance-seeds 5 --video none --out $B/disturbance_test_road
$PY -m sb3_edsac evaluate --policy edsac=$CKPT100 --policy dsac=$L/dsac_fp_nstep5/seed_2/model.zip \
  --policy rule --episodes 1 --duration 10 --disturbance --disturbance-seeds 5 --disturbance-highway-limits --video none \
  --out $B/disturbance_highway_limits
$PY -m sb3_edsac evaluate --policy lrcos_s0=$L/edsac_v1_nstep5_lrcos/seed_0/model.zip \
  --policy lrcos_s1=$L/edsac_v1_nstep5_lrcos/seed_1/model.zip --policy lrcos_s2=$L/edsac_v1_nstep5_lrcos/seed_2/model.zip \
  --episodes 100 --duration 100 --video none --out $B/highway_nstep5_lrcos
$PY -m sb3_edsac evaluate --policy g995_s0=$L/edsac_v1_nstep5_g995/seed_0/model.zip \
  --policy g995_s1=$L/edsac_v1_nstep5_g995/seed_1/model.zip --policy g995_s2=$L/edsac_v1_nstep5_g995/seed_2/model.zip \
  --episodes 100 --duration 100 --video none --out $B/highway_nstep5_g995
# (two processes side by side, one per core)
$PY -m sb3_edsac evaluate --policy te1_s0=$L/edsac_v1_nstep5_te1/seed_0/model.zip \
  --policy te1_s1=$L/edsac_v1_nstep5_te1/seed_1/model.zip --episodes 100 --duration 100 --video none --no-plots \
  --out $B/highway_nstep5_te1
$PY -m sb3_edsac evaluate --policy te1_s2=$L/edsac_v1_nstep5_te1/seed_2/model.zip --episodes 100 --duration 100 \
  --video none --no-plots --out $B/highway_nstep5_te1_s2
# Target entropy -1 together with gamma 0.995 (2 seeds, side by side).
for s in 0 1; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_te1_g995 --seed "$s" --steps 100000 --n-steps 5 --target-entropy -1 --gamma 0.995
done

# --- Fourth session (AMD EPYC: the same seed follows another trajectory than on the earlier Xeon) -------------------
# The target entropy -1 checkpoint candidate through the zoo path (seed 1), its protocol and disturbances (not swapped).
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml --seed 1 \
  --fixed-seed-eval 5000 -f benchmarks/results/zoo_te1 --verbose 0 --hyperparams target_entropy:-1.0
ZTE1=benchmarks/results/zoo_te1/edsac/edsac-Highway-v0_1/edsac-Highway-v0.zip
$PY -m sb3_edsac evaluate --policy edsac_te1=$ZTE1 --episodes 100 --duration 100 --disturbance --disturbance-seeds 5 \
  --video none --out $B/highway_checkpoint_te1
# Time headways (new protocol columns) of the rule driver, the bundled checkpoint and the candidate.
$PY -m sb3_edsac evaluate --policy rule --policy checkpoint=$CKPT100 --policy edsac_te1_zoo=$ZTE1 \
  --episodes 100 --duration 100 --video none --no-plots --out $B/highway_headway
# Gamma 0.995 with decayed rates (seed 0 only: 5/5 failures from 60k on), 100 s training episodes (seed 0).
$PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_g995_lrcos --seed 0 --steps 100000 --n-steps 5 --gamma 0.995 --lr cos_3e-4_3e-5
$PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_te1_ep1000 --seed 0 --steps 100000 --n-steps 5 --target-entropy -1 \
  --train-episode-steps 1000
# Longer runs: 200k env steps (target entropy -1 seeds 0 and 2, gamma 0.995 seed 0), then target entropy -1 to 300k.
for s in 0 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_te1_200k --seed "$s" --steps 200000 --n-steps 5 --target-entropy -1
done
$PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_g995_200k --seed 0 --steps 200000 --n-steps 5 --gamma 0.995
# (the 200k models were copied aside before the resume; the protocol ran on them)
$PY -m sb3_edsac evaluate --policy te1_200k_s0=$L/edsac_v1_nstep5_te1_200k/seed_0/model.zip \
  --policy te1_ep1000_s0=$L/edsac_v1_nstep5_te1_ep1000/seed_0/model.zip --episodes 100 --duration 100 --video none \
  --no-plots --out $B/highway_nstep5_te1_long
$PY -m sb3_edsac evaluate --policy te1_200k_s2=$L/edsac_v1_nstep5_te1_200k/seed_2/model.zip --episodes 100 --duration 100 \
  --video none --no-plots --out $B/highway_nstep5_te1_200k_s2
$PY -m sb3_edsac evaluate --policy g995_200k_s0=$L/edsac_v1_nstep5_g995_200k/seed_0/model.zip --episodes 100 --duration 100 \
  --video none --no-plots --out $B/highway_nstep5_g995_200k
# The 200k target entropy -1 seed 0 through the zoo path (bit-identical to the benchmark run), its disturbances and SUMO.
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 200000 \
  --seed 0 --fixed-seed-eval 5000 -f benchmarks/results/zoo_te1_200k --verbose 0 --hyperparams target_entropy:-1.0
ZTE2=benchmarks/results/zoo_te1_200k/edsac/edsac-Highway-v0_1/edsac-Highway-v0.zip
$PY -m sb3_edsac evaluate --policy edsac_te1_200k=$ZTE2 --policy rule --episodes 1 --duration 10 --disturbance \
  --disturbance-seeds 5 --video none --out $B/disturbance_test_road_te1_200k
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy edsac_te1_200k=$ZTE2 --policy checkpoint=$CKPT100 \
  --policy rule --episodes 100 --duration 100 --video none --no-plots --out $B/sumo_te1_200k
for s in 0 2; do
  $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5_te1_200k --seed "$s" --steps 300000 --n-steps 5 --target-entropy -1 --resume
done
# (the 300k models; the seed folder edsac_v1_nstep5_te1_200k now holds the 300k run)
for s in 0 2; do
  $PY -m sb3_edsac evaluate --policy te1_300k_s$s=$L/edsac_v1_nstep5_te1_200k/seed_$s/model.zip --episodes 100 --duration 100 \
    --video none --no-plots --out $B/highway_nstep5_te1_300k_s$s
done
$PY -m sb3_edsac evaluate --policy te1_300k_s0=$L/edsac_v1_nstep5_te1_200k/seed_0/model.zip --episodes 1 --duration 10 \
  --disturbance --disturbance-seeds 5 --video none --no-plots --out $B/disturbance_test_road_te1_300k
$PY -m sb3_edsac evaluate --policy te1_300k_s2=$L/edsac_v1_nstep5_te1_200k/seed_2/model.zip --episodes 1 --duration 10 \
  --disturbance --disturbance-seeds 5 --video none --no-plots --out $B/disturbance_test_road_te1_300k_s2
(cd $L && $PY ../../learning.py compare edsac_v1_nstep5 edsac_v1_nstep5_te1 edsac_v1_nstep5_te1_200k edsac_v1_nstep5_g995_200k \
  edsac_v1_nstep5_te1_ep1000 edsac_v1_nstep5_g995_lrcos --seeds 0 1 2 --last 5 --out comparison_session4)
# --- Fifth to eighth sessions: the zoo path to 500k env steps in one continuous run per seed ----------------------
# Target entropy -1, seeds 0 and 2, the replay buffer holding every transition; a checkpoint (model + replay buffer)
# every 100k. Seed 0 reproduces zoo_te1_200k to 200k, seed 2 the benchmark's edsac_v1_nstep5_te1_200k/seed_2; past
# 200k they differ from the benchmark's --resume runs (another trajectory from the resume on).
Z=benchmarks/results/zoo_te1_500k
zoo500k() {  # zoo500k SEED...: the continuous 500k runs of those seeds into $Z, one process each, started 20 s apart
  for s in "$@"; do
    $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 500000 \
      --seed "$s" --fixed-seed-eval 5000 -f $Z --verbose 0 --hyperparams target_entropy:-1.0 buffer_size:500001 &
    sleep 20
  done
  wait
}
zoo500k 0 2
# (run folder _1 is seed 0, _2 seed 2) the protocol and the disturbances of every 100k checkpoint (seed 0 at 200k: the
# final model of zoo_te1_200k / the benchmark's 200k run, measured above as te1_200k_s0 / edsac_te1_200k)
for k in 100 200 300 400 500; do
  for sr in "0 1" "2 2"; do
    set -- $sr
    [ "$k" = 200 ] && [ "$1" = 0 ] && continue
    ZIP=$Z/edsac/edsac-Highway-v0_$2/rl_model_${k}000_steps.zip
    $PY -m sb3_edsac evaluate --policy zoo_te1_${k}k_s$1=$ZIP --episodes 100 --duration 100 --video none --no-plots \
      --out $B/highway_zoo_te1_${k}k_s$1
    $PY -m sb3_edsac evaluate --policy zoo_te1_${k}k_s$1=$ZIP --episodes 1 --duration 10 --disturbance --disturbance-seeds 5 \
      --video none --no-plots --out $B/disturbance_test_road_zoo_te1_${k}k_s$1
  done
done
mkdir -p $L/zoo_te1_500k && cp $L/edsac_v1_nstep5_te1_200k/reference.json $L/zoo_te1_500k/
ln -sfn ../../zoo_te1_500k/edsac/edsac-Highway-v0_1 $L/zoo_te1_500k/seed_0
ln -sfn ../../zoo_te1_500k/edsac/edsac-Highway-v0_2 $L/zoo_te1_500k/seed_2
$PY benchmarks/learning.py summarize $L/zoo_te1_500k
# The SUMO backend's protocol of the fastest checkpoints (seed 0 at 500k, seed 2 at 400k).
for sk in "0 1 500" "2 2 400"; do
  set -- $sk
  $PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy zoo_te1_${3}k_s$1=$Z/edsac/edsac-Highway-v0_$2/rl_model_${3}000_steps.zip \
    --episodes 100 --duration 100 --video none --no-plots --out $B/sumo_zoo_te1_${3}k_s$1
done
# --- Ninth session: fine-tuning knobs from the 500k checkpoints (seeds 0 and 2) -----------------------------------
# "lr": Table II's start rates as constants (critic and encoder 8e-5, actor 5e-5, alpha 1e-4) instead of 3e-4;
# "lane0": half of the training starts in the rightmost lane (start_lane_weights 3:1:1:1), where the protocol starts and
# most of its failures happen in the first 20 s; "plain": the same continuation without a knob (the control).
# Everything else as the 500k runs; the fixed-seed evaluations stay on uniform starts. The two knobs and two seeds ran
# as four processes on the 2 cores, the two controls niced beside them.
TABLE2_RATES="learning_rate:8e-5 critic_learning_rate:8e-5 actor_learning_rate:5e-5 ent_coef_learning_rate:1e-4"
run_of() {  # the run folder of seed $2 under log folder $1 (folder numbers follow the start order, not the seed)
  $PY -c "import json, pathlib, sys; print(next(p.parent.name for p in sorted(pathlib.Path(sys.argv[1]).glob('edsac/*/sb3_edsac_run.json'))
    if json.loads(p.read_text())['seed'] == int(sys.argv[2])))" "$1" "$2"
}
final_zip() {  # final_zip STUDY SEED: the final model of that seed's run under benchmarks/results/STUDY
  echo benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $2)/edsac-Highway-v0.zip
}
resume() {  # resume STUDY RUN_DIR TOTAL_STEPS SEED "HYPERPARAMS" [more train options]: continue RUN_DIR to TOTAL_STEPS
  local study=$1 src=$2 n=$3 seed=$4 hp=$5
  shift 5
  $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n "$n" \
    --seed "$seed" --fixed-seed-eval 5000 -f benchmarks/results/$study --verbose 0 --resume "$src" \
    --hyperparams target_entropy:-1.0 buffer_size:$((n + 1)) $hp "$@"
}
behaviour() {  # behaviour NAME ZIP: the protocol (100 x 100 s, seeds 0-99) and the test-road disturbances
  $PY -m sb3_edsac evaluate --policy "$1=$2" --episodes 100 --duration 100 --video none --no-plots --out $B/highway_$1
  $PY -m sb3_edsac evaluate --policy "$1=$2" --episodes 1 --duration 10 --disturbance --disturbance-seeds 5 --video none \
    --no-plots --out $B/disturbance_test_road_$1
}
settle() {  # settle NAME ZIP: the checkpoint rule's 200 more protocol episodes (seeds 100-299, docs/interpretations.md)
  $PY -m sb3_edsac evaluate --policy "$1=$2" --episodes 200 --seed 100 --duration 100 --video none --no-plots \
    --out $B/highway_seeds100_$1
}
warmup_run() {  # warmup_run STUDY SEED HYPERPARAMS...: 100k env steps of the 500k runs' setting with the IDM + MOBIL warm-up
  # (SAVE_FREQ: env steps between checkpoints, 25k unless set; DRIVER_KWARGS: the driver's settings as JSON, if set;
  # N_STEPS: the budget, 100k unless set; KEEP_BUFFERS: --keep-buffers, if set)
  local study=$1 seed=$2
  shift 2
  $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml \
    -n "${N_STEPS:-100000}" --seed "$seed" --fixed-seed-eval 5000 -f benchmarks/results/$study --verbose 0 \
    --save-freq "${SAVE_FREQ:-25000}" ${KEEP_BUFFERS:+--keep-buffers "$KEEP_BUFFERS"} --warmup-driver idm \
    ${DRIVER_KWARGS:+--driver-kwargs "$DRIVER_KWARGS"} --hyperparams target_entropy:-1.0 "$@"
}
warmup_seeds() {  # warmup_seeds STUDY "SEEDS" HYPERPARAMS...: warmup_run for each seed at once (12 s apart), then wait
  local study=$1 seeds=$2
  shift 2
  for s in $seeds; do
    warmup_run "$study" "$s" "$@" &
    sleep 12
  done
  wait
}
lane_rows() {  # lane_rows STUDY "SEEDS": lane-keeping rows of the seeds' final models (appended to behaviour/lane_keeping.md)
  local rows=()
  for s in $2; do rows+=(--policy "$1, seed $s=$(final_zip $1 $s)"); done
  $PY benchmarks/lane_keeping.py "${rows[@]}" --episodes 20
}
summarize() {  # summarize STUDY [SEEDS]: learning curves and table of the seeds (default 0 2) under benchmarks/results/STUDY
  mkdir -p $L/$1 && cp $L/edsac_v1_nstep5_te1_200k/reference.json $L/$1/
  for s in ${2:-0 2}; do ln -sfn ../../$1/edsac/$(run_of benchmarks/results/$1 $s) $L/$1/seed_$s; done
  $PY benchmarks/learning.py summarize $L/$1
}
for s in 0 2; do
  R=$Z/edsac/edsac-Highway-v0_$((s / 2 + 1))  # the 500k run folders: _1 is seed 0, _2 seed 2
  (renice -n 19 $BASHPID > /dev/null && resume zoo_te1_ft_plain $R 600000 $s "") &  # niced: the control
  sleep 20
  resume zoo_te1_ft_lr $R 600000 $s "$TABLE2_RATES" &
  sleep 20
  resume zoo_te1_ft_lane0 $R 600000 $s "" --env-kwargs 'config:{"start_lane_weights":[3,1,1,1]}' &
  sleep 20
done
wait
for knob in plain lr lane0; do
  for s in 0 2; do behaviour ft_${knob}_600k_s$s $(final_zip zoo_te1_ft_$knob $s); done
  summarize zoo_te1_ft_$knob
done
# The checkpoint rule's settling run: the no-knob seed 0 at 600k passes the return and the disturbances and is within
# 10 protocol failures of the checkpoint, so both run 200 more episodes.
settle checkpoint $CKPT100
settle ft_plain_600k_s0 $(final_zip zoo_te1_ft_plain 0)
# Where the protocol's failures come from: the 500k checkpoints from random start lanes (the protocol: the rightmost).
for s in 0 2; do
  $PY -m sb3_edsac evaluate --policy zoo_te1_500k_s$s=$Z/edsac/edsac-Highway-v0_$((s / 2 + 1))/rl_model_500000_steps.zip \
    --episodes 100 --duration 100 --start-lane random --video none --no-plots --out $B/highway_zoo_te1_500k_s${s}_random_lane
done
# Table II's rates 100k and 200k more (600k -> 700k -> 800k), each from the last one's final checkpoint; the 700k
# seed 0 (13 failures of 100) also on seeds 100-299 (is it a lucky count?) and on SUMO.
PREV=zoo_te1_ft_lr
for k in 700 800; do
  for s in 0 2; do
    resume zoo_te1_ft_lr_${k}k benchmarks/results/$PREV/edsac/$(run_of benchmarks/results/$PREV $s) ${k}000 $s "$TABLE2_RATES" &
    sleep 60
  done
  wait
  for s in 0 2; do behaviour ft_lr_${k}k_s$s $(final_zip zoo_te1_ft_lr_${k}k $s); done
  summarize zoo_te1_ft_lr_${k}k
  PREV=zoo_te1_ft_lr_${k}k
done
settle ft_lr_700k_s0 $(final_zip zoo_te1_ft_lr_700k 0)
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy ft_lr_700k_s0=$(final_zip zoo_te1_ft_lr_700k 0) \
  --episodes 100 --duration 100 --video none --no-plots --out $B/sumo_ft_lr_700k_s0
# The strongest candidate kept with its card (not the bundled checkpoint: 7 of 10 disturbances settled); the card's
# title and its replay line were then edited by hand to say it is a candidate.
F=benchmarks/results/zoo_te1_ft_lr_700k
$PY -m sb3_edsac bundle $F/edsac/$(run_of $F 0) --to studies/paper_reproduction/candidates/ft_lr_700k_s0 \
  --notes studies/paper_reproduction/candidates/ft_lr_700k_s0_notes.md
# --- Tenth session: two more seeds (1 and 3) of the continuous 500k runs -------------------------------------------
# The same command as seeds 0 and 2 above, into the same log folder (run folders _3 and _4, found by their run records),
# from a frozen copy of the code, one process per core; the protocol and the test-road disturbances of the final models.
zoo500k 1 3
# Each 500k model through the protocol and the disturbances while its run goes on 100k with Table II's rates (as seeds 0
# and 2 in the ninth session; their no-knob control below).
for s in 1 3; do
  resume zoo_te1_ft_lr $Z/edsac/$(run_of $Z $s) 600000 $s "$TABLE2_RATES" &
  behaviour zoo_te1_500k_s$s $Z/edsac/$(run_of $Z $s)/rl_model_500000_steps.zip
done
wait
for s in 1 3; do behaviour ft_lr_600k_s$s $(final_zip zoo_te1_ft_lr $s); done
summarize zoo_te1_500k "0 1 2 3"
summarize zoo_te1_ft_lr "0 1 2 3"
# The no-knob control for seeds 1 and 3 (the same 100k from 500k without Table II's rates), as for seeds 0 and 2.
for s in 1 3; do resume zoo_te1_ft_plain $Z/edsac/$(run_of $Z $s) 600000 $s "" & sleep 15; done
wait
for s in 1 3; do behaviour ft_plain_600k_s$s $(final_zip zoo_te1_ft_plain $s); done
summarize zoo_te1_ft_plain "0 1 2 3"
# Seed 1 at 500k passes the return (card 20,297) and the disturbances (10 of 10) with 12 protocol failures, within 10 of
# the checkpoint's 18: the rule's settling run (49 in 300 against 52), then SUMO; it replaces the bundled checkpoint.
settle zoo_te1_500k_s1 $Z/edsac/$(run_of $Z 1)/rl_model_500000_steps.zip
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy zoo_te1_500k_s1=$Z/edsac/$(run_of $Z 1)/rl_model_500000_steps.zip \
  --episodes 100 --duration 100 --video none --no-plots --out $B/sumo_zoo_te1_500k_s1
$PY -m sb3_edsac bundle $Z/edsac/$(run_of $Z 1) --to models/edsac_highway --notes studies/paper_reproduction/checkpoint_notes.md
# --- Eleventh session: one gradient update per env step (train_freq 1) for 100k env steps ---------------------------
# The 500k runs' setting (5-step returns, target entropy -1) with train_freq 1 instead of 4: ~98k updates in 100k env
# steps, as many as the 500k runs had made by ~390k. Seeds 0-2 at once on the 2 cores (three processes), from a frozen
# copy of the code, a checkpoint every 25k; then the protocol and the test-road disturbances of the final models, and
# the 500k runs' first 100k env steps / first 100k updates beside them (the same seeds).
T=zoo_te1_tf1
for s in 0 1 2; do
  $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 100000 \
    --seed "$s" --fixed-seed-eval 5000 -f benchmarks/results/$T --verbose 0 --save-freq 25000 \
    --hyperparams target_entropy:-1.0 train_freq:1 &
  sleep 20
done
wait
for s in 0 1 2; do behaviour ${T}_100k_s$s $(final_zip $T $s); done
summarize $T "0 1 2"
for axis in steps updates; do
  (cd $L && $PY ../../learning.py compare zoo_te1_500k $T --seeds 0 1 2 --axis $axis --until 100000 --out comparison_tf1_$axis)
done
# The other side of the trade: the same updates on twice the data. train_freq 8 for 200k env steps (25k updates, as
# train_freq 4 makes in 100k), seeds 0-2 at once, a checkpoint every 50k.
T8=zoo_te1_tf8
for s in 0 1 2; do
  $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 200000 \
    --seed "$s" --fixed-seed-eval 5000 -f benchmarks/results/$T8 --verbose 0 --save-freq 50000 \
    --hyperparams target_entropy:-1.0 train_freq:8 buffer_size:200001 &
  sleep 15
done
wait
summarize $T8 "0 1 2"
# (Stopped at 125k-130k env steps, 15.4k-16.3k updates, for the session's end; compared at the common 125k / 15.5k.)
for au in "steps 125000" "updates 15500"; do
  set -- $au
  (cd $L && $PY ../../learning.py compare zoo_te1_500k $T8 --seeds 0 1 2 --axis $1 --until $2 --out comparison_tf8_$1)
done
# --- Twelfth session: the IDM + MOBIL driver drives the first env steps (sb3-edsac train --warmup-driver idm) --------
# The 500k runs' setting (5-step returns, target entropy -1, train_freq 4) for 100k env steps, of which the driver acts
# the first 20k, then (a second study) the first 50k (warmup_steps; updates start at learning_starts = 2k as before,
# on the driver's transitions); seeds 0-3 at once on the 2 cores (four processes) from a frozen copy of the code; then
# the protocol and the test-road disturbances of the final models, and the 500k runs' first 100k env steps beside them
# (the same seeds).
for wu in 20000 50000; do
  W=zoo_te1_wu$((wu / 1000))k
  warmup_seeds $W "0 1 2 3" warmup_steps:$wu
  summarize $W "0 1 2 3"
  (cd $L && $PY ../../learning.py compare zoo_te1_500k $W --seeds 0 1 2 3 --until 100000 --out comparison_wu$((wu / 1000))k)
done
for W in zoo_te1_wu20k zoo_te1_wu50k; do
  for s in 0 1 2 3; do behaviour ${W}_100k_s$s $(final_zip $W $s); done
done
# --- Fourteenth session: the same 20k warm-up with noise on the driver's actions (warmup_noise_std) ----------------
# Gaussian noise of std 0.3 in the scaled action units on both the steering-wheel increment and the acceleration
# (DART's noise injection), so the driver's data also holds states off the lane centre and how it gets back. The
# noisy driver first (10 episodes of 500 steps, seeds 1000-1009, BENCHMARKS.md): at 0.3 / 0.3 it returns 14.9k
# without a failure (without noise 21.0k), its lane-centre offset p95 0.62 m (0.43 m); at 0.6 / 0.3 it fails 6 of 10.
$PY benchmarks/noisy_driver.py --std 0 0 --std 0.1 0.1 --std 0.3 0 --std 0.3 0.3 --std 0.6 0.3 \
  --out benchmarks/results/noisy_driver.json
# Seeds 0-3 at once on the 2 cores from a frozen copy of the code (started in the thirteenth and fourteenth sessions,
# lost to machine restarts at 60k-85k, finished in the fifteenth: 100k in ~50 min each, runs are deterministic, the
# evaluations matched up to the restarts); then the protocol and the disturbances.
W=zoo_te1_wu20k_n3
warmup_seeds $W "0 1 2 3" warmup_steps:20000 warmup_noise_std:0.3
summarize $W "0 1 2 3"
(cd $L && $PY ../../learning.py compare zoo_te1_500k zoo_te1_wu20k $W --seeds 0 1 2 3 --until 100000 --out comparison_wu20k_n3)
for s in 0 1 2 3; do behaviour ${W}_100k_s$s $(final_zip $W $s); done
# --- Fifteenth session: seeds 1 and 3 without a warm-up to 100k, so every warm-up row of the protocol table has four
# control seeds (the 500k runs kept no 100k models of seeds 1 and 3). The 500k runs' setting (buffer_size included).
# Not a copy of their first 100k: the training episodes agree to the digit up to the first update (2k env steps),
# then differ in the 4th decimal and grow apart; the tenth session's code gives this session's digits on this
# session's machine, so it is the machine's floating point, not the code (a run repeats exactly on one machine).
for s in 1 3; do
  $PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 --conf-file zoo_configs/reduced_budget/edsac.yml -n 100000 \
    --seed "$s" --fixed-seed-eval 5000 -f benchmarks/results/zoo_te1_100k --verbose 0 --save-freq 25000 \
    --hyperparams target_entropy:-1.0 buffer_size:500001 &
  sleep 12
done
wait
for s in 1 3; do behaviour zoo_te1_100k_rerun_s$s $(final_zip zoo_te1_100k $s); done  # not the 500k runs' 100k: _rerun
# The same warm-up with noise on the steering only (std 0.3 / 0: the driver's lateral spread of 0.3 / 0.3, 15.9k
# without a failure), seeds 0-2 (three, to fit the session), started beside the two reruns above.
WS=zoo_te1_wu20k_n3s
warmup_seeds $WS "0 1 2" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]"
summarize $WS "0 1 2"
(cd $L && $PY ../../learning.py compare zoo_te1_500k zoo_te1_wu20k zoo_te1_wu20k_n3 $WS --seeds 0 1 2 --until 100000 \
  --out comparison_wu20k_n3s)
for s in 0 1 2; do behaviour ${WS}_100k_s$s $(final_zip $WS $s); done
# --- Sixteenth session: seed 3 of the steering-noise warm-up (a four-seed row), and the warm-up as a hand-over per
# episode (warmup_handover, JSRL's jump-start): the driver drives each episode's first h env steps, h falling linearly
# from 500 (a whole 50 s episode) at step 0 to 0 at 40k, the learner the rest and every step from 40k on. Seeds 0-3,
# started with the steering seed 3 (five processes on the 2 cores) from a frozen copy of the code.
warmup_run $WS 3 warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" &
H=zoo_te1_ho40k
warmup_seeds $H "0 1 2 3" warmup_steps:40000 warmup_handover:500  # its wait also waits for the seed 3 above
summarize $WS "0 1 2 3"
summarize $H "0 1 2 3"
(cd $L && $PY ../../learning.py compare zoo_te1_500k zoo_te1_wu20k zoo_te1_wu20k_n3 $WS --seeds 0 1 2 3 --until 100000 \
  --out comparison_wu20k_n3s)
(cd $L && $PY ../../learning.py compare zoo_te1_500k zoo_te1_wu20k $H --seeds 0 1 2 3 --until 100000 --out comparison_ho40k)
behaviour ${WS}_100k_s3 $(final_zip $WS 3)
for s in 0 1 2 3; do behaviour ${H}_100k_s$s $(final_zip $H $s); done
# Random actions first, then the driver (warmup_start, new): SB3's uniform actions for the first 2k env steps, as in a
# run without a warm-up (learning_starts), then the IDM + MOBIL driver for 20k (warmup_steps 22k), then the learner.
# The question: do the random start's crashes (both road edges, 300-600 learner failures in the first 100k without a
# warm-up, none before 20k with the block warm-up) keep the warm-up's policies off the right edge?
R=zoo_te1_rs2k_wu20k
warmup_seeds $R "0 1 2 3" warmup_start:2000 warmup_steps:22000
summarize $R "0 1 2 3"
(cd $L && $PY ../../learning.py compare zoo_te1_500k zoo_te1_wu20k $H $R --seeds 0 1 2 3 --until 100000 --out comparison_rs2k)
for s in 0 1 2 3; do behaviour ${R}_100k_s$s $(final_zip $R $s); done
# Who drove the warm-ups and who failed in them, over the first 100k env steps of every warm-up run and of the runs
# without one (training episodes from the Monitor files; an episode shorter than 500 steps ended in a failure).
$PY benchmarks/warmup_share.py --until 100000 --out $L/warmup_share_100k.md \
  benchmarks/results/zoo_te1_500k/edsac/*/ benchmarks/results/zoo_te1_100k/edsac/*/ \
  benchmarks/results/zoo_te1_wu{20k,50k,20k_n3,20k_n3s}/edsac/*/ benchmarks/results/{$H,$R}/edsac/*/
# How precisely the policies keep the rightmost lane (the off-road failures come without a lane change): the first 20
# protocol episodes of every final model still on disk (the twelfth session's warm-up models were lost with its
# machine), the IDM + MOBIL driver and the bundled checkpoint.
LK=(--policy "IDM + MOBIL=idm" --policy "bundled checkpoint=models/edsac_highway/model.zip")
for st in zoo_te1_100k zoo_te1_wu20k_n3 zoo_te1_wu20k_n3s $H $R; do
  for s in 0 1 2 3; do
    z=$(final_zip $st $s 2> /dev/null) && [ -f "$z" ] && LK+=(--policy "$st, seed $s=$z")
  done
done
$PY benchmarks/lane_keeping.py "${LK[@]}" --episodes 20 --out studies/paper_reproduction/behaviour/lane_keeping.md
# The same over training: the 25k / 50k / 75k checkpoints of the no-warm-up reruns (seeds 1, 3), the random-first runs
# (seeds 0-3) and the hand-over's seeds 0 and 1, next to their 100k rows of lane_keeping.md (rows sorted by run and
# budget into behaviour/lane_keeping_checkpoints.md).
CK=()
for k in 25000 50000 75000; do
  for rs in "zoo_te1_100k 1" "zoo_te1_100k 3" "$R 0" "$R 1" "$R 2" "$R 3" "$H 0" "$H 1"; do
    set -- $rs
    CK+=(--policy "$1, seed $2, $((k / 1000))k=benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $2)/rl_model_${k}_steps.zip")
  done
done
$PY benchmarks/lane_keeping.py "${CK[@]}" --episodes 20
# --- Seventeenth session: a falling target entropy after the steering-noise warm-up (target_entropy_final and
# target_entropy_decay, new): the alpha loss's target -1 up to 30k env steps, linear to -4 at 80k, -4 after; seeds 0-3
# from a frozen copy of the code (they repeat the steering-noise runs to the digit up to 30k). Then seeds 4 and 5 of
# the steering-noise warm-up itself (a six-seed row of the safest warm-up), run with the best_model.zip measurements.
T4=zoo_te1_wu20k_n3s_te4
warmup_seeds $T4 "0 1 2 3" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" target_entropy_final:-4.0 \
  "target_entropy_decay:[30000,80000]"
summarize $T4 "0 1 2 3"
(cd $L && $PY ../../learning.py compare zoo_te1_500k $WS $T4 --seeds 0 1 2 3 --until 100000 --out comparison_n3s_te4)
for s in 0 1 2 3; do behaviour ${T4}_100k_s$s $(final_zip $T4 $s); done
# The actor's noise (median pre-squash std per action dimension at 2000 replay-buffer states, alpha, the target) at
# the 50k / 75k / 100k checkpoints of both settings.
AN=()
for st in $WS $T4; do
  for s in 0 1 2 3; do
    for k in 50000 75000 100000; do
      AN+=(--policy "$st, seed $s, $((k / 1000))k=benchmarks/results/$st/edsac/$(run_of benchmarks/results/$st $s)/rl_model_${k}_steps.zip")
    done
  done
done
$PY benchmarks/actor_noise.py "${AN[@]}" --out $L/actor_noise_te4.md
lane_rows $T4 "0 1 2 3"
warmup_seeds $WS "4 5" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" &
# best_model.zip, the zoo's pick (its EvalCallback: 5 episodes every 20k, the best mean return), where it is not the
# 100k model: the same protocol and disturbances, as an SB3 user who deploys best_model.zip would get.
for rs in "zoo_te1_100k 3" "zoo_te1_wu20k_n3 1" "zoo_te1_wu20k_n3 2" "zoo_te1_wu20k_n3 3" "$WS 0" "$WS 1" "$H 1" "$H 2" \
  "$R 0" "$R 2" "$R 3"; do
  set -- $rs
  behaviour ${1}_best_s$2 benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $2)/best_model.zip
done
wait
summarize $WS "0 1 2 3 4 5"
for s in 4 5; do behaviour ${WS}_100k_s$s $(final_zip $WS $s); done
lane_rows $WS "4 5"
# Rates decayed inside the 100k (Table II anneals every rate by a cosine): the steering-noise warm-up with all four
# rates cos 3e-4 -> 3e-5 over the run, seeds 0 and 1 (two processes, next to the constant-rate seeds 0 and 1), the
# question being whether the checkpoint-to-checkpoint swings of the warm-up runs settle.
C="'cos_3e-4_3e-5'"  # quoted: the zoo's --hyperparams evaluates each value
WC=zoo_te1_wu20k_n3s_cos
warmup_seeds $WC "0 1" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "learning_rate:$C" "critic_learning_rate:$C" \
  "actor_learning_rate:$C" "ent_coef_learning_rate:$C"
summarize $WC "0 1"
(cd $L && $PY ../../learning.py compare zoo_te1_500k $WS $WC --seeds 0 1 --until 100000 --out comparison_n3s_cos)
for s in 0 1; do behaviour ${WC}_100k_s$s $(final_zip $WC $s); done
lane_rows $WC "0 1"
# Eighteenth session. Four more seeds of the annealed rates (checkpoints every 10k, for the selection below), then the
# same with gamma 0.995 (the one knob that made the policies overtake, third session; seeds 0 and 1) while the
# annealed-rate seeds are measured: the protocol of the 100k models, and a checkpoint chosen per run by the protocol on
# held-out seeds (5000-5019, sb3-edsac select, the eighteenth session's benchmarks/select_checkpoint.py: fewest failures,
# then return) from 60k on, whose pick is
# then measured on the protocol's seeds 0-99 where it is not the 100k model.
SAVE_FREQ=10000 warmup_seeds $WC "2 3 4 5" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "learning_rate:$C" \
  "critic_learning_rate:$C" "actor_learning_rate:$C" "ent_coef_learning_rate:$C"
WG=zoo_te1_wu20k_n3s_cos_g995
SAVE_FREQ=10000 warmup_seeds $WG "0 1" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "learning_rate:$C" \
  "critic_learning_rate:$C" "actor_learning_rate:$C" "ent_coef_learning_rate:$C" gamma:0.995 &
summarize $WC "0 1 2 3 4 5"
(cd $L && $PY ../../learning.py compare $WS $WC --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_cos6)
for s in 2 3 4 5; do behaviour ${WC}_100k_s$s $(final_zip $WC $s); done
select_picks() {  # select_picks STUDY "SEEDS" OUT: held-out protocol selection from 60k; the protocol of each pick not final
  mkdir -p $L/$3
  for s in $2; do
    $PY -m sb3_edsac select benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $s) --from-steps 60000 \
      --episodes 20 --out $L/$3/seed_$s.md --json $L/$3/seed_$s.json
    pick=$($PY -c "import json, sys; print(*json.load(open(sys.argv[1]))['picks'].values())" $L/$3/seed_$s.json)
    case $pick in */edsac-Highway-v0.zip) ;; *) behaviour ${1}_sel_s$s "$pick" ;; esac
  done
}
select_picks $WC "2 3 4 5" selection_n3s_cos
wait
summarize $WG "0 1"
(cd $L && $PY ../../learning.py compare $WC $WG --seeds 0 1 --until 100000 --out comparison_n3s_cos_g995)
for s in 0 1; do behaviour ${WG}_100k_s$s $(final_zip $WG $s); done
select_picks $WG "0 1" selection_n3s_cos_g995
# The selection on the constant-rate steering-noise setting: two more seeds (6, 7) with checkpoints every 10k.
SAVE_FREQ=10000 warmup_seeds $WS "6 7" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]"
summarize $WS "0 1 2 3 4 5 6 7"
for s in 6 7; do behaviour ${WS}_100k_s$s $(final_zip $WS $s); done
select_picks $WS "6 7" selection_n3s
# Nineteenth session. The two steering-noise seeds with checkpoints (6, 7) continued from 100k to 300k env steps at
# constant rates, checkpoints every 20k; the checkpoint chosen by sb3-edsac select --rule faster (the fewest failures
# among the checkpoints at least as fast as the traffic) from 120k on, and the protocol of the 300k models and the picks.
continue_seeds() {  # continue_seeds NEW_STUDY FROM_STUDY TOTAL_STEPS "HYPERPARAMS" [more train options]: seeds $PAIR
  # (6 7) at once, checkpoints every 20k
  local new=$1 from=$2 n=$3 hp=$4 s
  shift 4
  for s in ${PAIR:-6 7}; do
    resume $new benchmarks/results/$from/edsac/$(run_of benchmarks/results/$from $s) $n $s "$hp" --save-freq 20000 "$@" &
    sleep 15
  done
  wait
}
select_faster() {  # select_faster STUDY FROM_STEPS OUT: seeds $PAIR (6 7) by --rule faster; the protocol of the finals and picks
  local runs=() s pick
  for s in ${PAIR:-6 7}; do runs+=(benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $s)); done
  mkdir -p $L/$3
  $PY -m sb3_edsac select "${runs[@]}" --from-steps $2 --episodes 20 --rule faster --workers 2 --out $L/$3/selection.md \
    --json $L/$3/selection.json
  for s in ${PAIR:-6 7}; do behaviour ${1}_s$s $(final_zip $1 $s) & done
  wait
  for s in ${PAIR:-6 7}; do
    pick=$($PY -c "import json, sys; print(json.load(open(sys.argv[1]))['picks'][sys.argv[2]])" $L/$3/selection.json \
      benchmarks/results/$1/edsac/$(run_of benchmarks/results/$1 $s))
    case $pick in */edsac-Highway-v0.zip) ;; *) behaviour ${1}_sel_s$s "$pick" & ;; esac
  done
  wait
}
W3=${WS}_300k
continue_seeds $W3 $WS 300000 ""
summarize $W3 "6 7"
select_faster $W3 120000 selection_n3s_300k
# Then 100k more with Table II's rates (the knob that lowered the failures after 500k, tenth session), checkpoints
# every 20k, the same selection from 320k, and the timing of sb3-edsac select --workers 1 against 2 (2 checkpoints x 10
# episodes of seeds 6000-6009, the same scores). The 400k model of seed 7 is a checkpoint-rule candidate: its 200 more
# protocol episodes (seeds 100-299).
W4=${W3}_ft_lr
continue_seeds $W4 $W3 400000 "$TABLE2_RATES"
summarize $W4 "6 7"
R6=benchmarks/results/$W4/edsac/$(run_of benchmarks/results/$W4 6)
for w in 1 2; do time $PY -m sb3_edsac select $R6 --from-steps 380000 --episodes 10 --seed 6000 --workers $w; done
select_faster $W4 320000 selection_n3s_300k_ft_lr
settle ${W4}_s7 $(final_zip $W4 7)
# Twentieth session: the same schedule on two new seeds (8, 9) from scratch, to tell the schedule from seeds 6 and 7:
# the steering-noise warm-up to 100k (checkpoints every 20k), 100k -> 300k at constant rates, 300k -> 400k with Table
# II's rates (run as one chain per seed, both chains at once, from a frozen copy of the code); the protocol of the
# 100k, 300k and 400k models (no selection: on seeds 6 and 7 it did not find safer checkpoints).
SAVE_FREQ=20000 warmup_seeds $WS "8 9" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]"
for s in 8 9; do behaviour ${WS}_100k_s$s $(final_zip $WS $s) & done
wait
PAIR="8 9" continue_seeds $W3 $WS 300000 ""
for s in 8 9; do behaviour ${W3}_s$s $(final_zip $W3 $s) & done
wait
PAIR="8 9" continue_seeds $W4 $W3 400000 "$TABLE2_RATES"
summarize $WS "0 1 2 3 4 5 6 7 8 9"
summarize $W3 "6 7 8 9"
for s in 8 9; do behaviour ${W4}_s$s $(final_zip $W4 $s) & done
wait
summarize $W4 "6 7 8 9"
# Twenty-first session: a risk-averse actor (risk_coef 2: the actor climbs min_i (mu_i - 2 sigma_i), a lower quantile
# of the learned return, instead of min_i mu_i) on the same 300k models, 300k -> 400k with Table II's rates as W4, so
# each seed's risk-neutral 400k model is its control; the critic's std before the buffer's failures first.
$PY benchmarks/critic_std.py --policy "seed 6, 400k=$(dirname $(final_zip $W4 6))/rl_model_400000_steps.zip" \
  --policy "seed 8, 400k=$(dirname $(final_zip $W4 8))/rl_model_400000_steps.zip" --out $B/critic_std_n3s_400k.md
W5=${W3}_ft_lr_risk2.0
for pair in "6 7" "8 9"; do
  PAIR="$pair" continue_seeds $W5 $W3 400000 "$TABLE2_RATES risk_coef:2.0"
  for s in $pair; do behaviour ${W5}_s$s $(final_zip $W5 $s) & done
  wait
done
summarize $W5 "6 7 8 9"
settle ${W5}_s9 $(final_zip $W5 9)  # the fewest protocol failures of the four (9): the checkpoint rule's 200 more
$PY -m sb3_edsac bundle $(dirname $(final_zip $W5 9)) --to studies/paper_reproduction/candidates/risk2_400k_s9 \
  --notes studies/paper_reproduction/candidates/risk2_400k_s9_notes.md  # a candidate: 5 of 10 disturbances settle
# risk_coef 5 on seeds 6 and 7 (the same resumption), for the size of the effect against k.
W6=${W3}_ft_lr_risk5.0
continue_seeds $W6 $W3 400000 "$TABLE2_RATES risk_coef:5.0"
for s in 6 7; do behaviour ${W6}_s$s $(final_zip $W6 $s) & done
wait
summarize $W6 "6 7"
# Twenty-second session: risk_coef 2 from the first update instead of a fine-tuning: the steering-noise warm-up
# schedule from scratch to 100k (seeds 0-5, two chains of three seeds at once from a frozen copy of the code), each seed
# against its risk-neutral run of the same schedule ($WS); the protocol and the disturbances of the 100k models.
W7=${WS}_risk2.0
for chain in "0 2 4" "1 3 5"; do
  (
    for s in $chain; do
      SAVE_FREQ=20000 warmup_run $W7 $s warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" risk_coef:2.0
      behaviour ${W7}_100k_s$s $(final_zip $W7 $s)
    done
  ) &
  sleep 15
done
wait
summarize $W7 "0 1 2 3 4 5"
(cd $L && $PY ../../learning.py compare $WS $W7 --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_risk2)
# Twenty-third session: the two risk-averse 100k models with the fewest protocol failures (seeds 1 and 3: 3 and 2 of
# 100) continued as the risk-neutral seeds 6-9 were (100k -> 300k at constant rates, then 300k -> 400k with Table
# II's rates), risk_coef 2 kept; the protocol and the disturbances of the 300k and 400k models. The risk-neutral 300k /
# 400k models of seeds 6-9 are the reference. (Run as one chain per seed from a frozen copy of the code, the same
# commands; the chains only skip the waits.)
W8=${W7}_300k
W9=${W8}_ft_lr
PAIR="1 3" continue_seeds $W8 $W7 300000 "risk_coef:2.0"
for s in 1 3; do behaviour ${W8}_s$s $(final_zip $W8 $s) & done
wait
PAIR="1 3" continue_seeds $W9 $W8 400000 "$TABLE2_RATES risk_coef:2.0"
for s in 1 3; do behaviour ${W9}_s$s $(final_zip $W9 $s) & done
wait
summarize $W8 "1 3"
summarize $W9 "1 3"
# Twenty-fourth session: DSAC-T (variant t: twin critics, sigma's TD bound adaptive, 3 sigma_bar, instead of v1's
# fixed b = 10) on the steering-noise warm-up schedule from scratch to 100k, risk-neutral and with risk_coef 2, seeds 0-2
# (one chain per arm, both at once from a frozen copy of the code), against the DSAC-v1 runs of the same seeds and
# schedule ($WS, $W7); the protocol and the disturbances of the 100k models.
WT=${WS}_t
WT2=${WS}_t_risk2.0
t_chain() {  # t_chain STUDY HYPERPARAMS...: seeds 0, 1, 2 in turn of the schedule with DSAC-T, each followed by its behaviour
  local study=$1 s
  shift
  for s in 0 1 2; do
    SAVE_FREQ=20000 warmup_run $study $s warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "variant:'t'" "$@" --keep-buffers 1
    behaviour ${study}_100k_s$s $(final_zip $study $s)
  done
}
t_chain $WT &
sleep 15
t_chain $WT2 risk_coef:2.0 &
wait
# The DSAC-T risk-averse seed 1 (1 protocol failure in 100, the fewest of the six): the checkpoint rule's 200 more
# protocol episodes (seeds 100-299), picked by its protocol.
settle ${WT2}_100k_s1 $(final_zip $WT2 1)
summarize $WT "0 1 2"
summarize $WT2 "0 1 2"
(cd $L && $PY ../../learning.py compare $WS $W7 $WT $WT2 --seeds 0 1 2 --until 100000 --out comparison_n3s_dsac_t)
# The critics' std at 100k before the buffers' failures: DSAC-T against v1 (v1 risk-neutral: seed 6, the first run of
# this schedule that kept its 100k replay buffer).
CS=(--policy "v1, seed 6=$(dirname $(final_zip $WS 6))/rl_model_100000_steps.zip")
for s in 0 1 2; do
  CS+=(--policy "v1, risk_coef 2, seed $s=$(dirname $(final_zip $W7 $s))/rl_model_100000_steps.zip"
    --policy "DSAC-T, seed $s=$(dirname $(final_zip $WT $s))/rl_model_100000_steps.zip"
    --policy "DSAC-T, risk_coef 2, seed $s=$(dirname $(final_zip $WT2 $s))/rl_model_100000_steps.zip")
done
$PY benchmarks/critic_std.py "${CS[@]}" --out $B/critic_std_100k_dsac_t.md
# Twenty-fifth session: the two DSAC-T risk-averse 100k models with the fewest protocol failures (seeds 1 and 0: 1 and
# 10 of 100; picked by their protocol, as the v1 risk-averse seeds 1 and 3 were for $W8) continued 100k -> 300k at
# constant rates, variant t and risk_coef 2 kept, the newest replay buffer kept (a 300k buffer is ~780 MB); the
# protocol and the disturbances of the 200k checkpoints and the 300k models. Against $W8's v1 risk-averse seeds 1 and 3
# at 300k. (Run as one chain per seed from a frozen copy of the code, the same commands.)
WT3=${WT2}_300k
PAIR="1 0" continue_seeds $WT3 $WT2 300000 "variant:'t' risk_coef:2.0" --keep-buffers 1
for s in 1 0; do
  behaviour ${WT3}_200k_s$s $(dirname $(final_zip $WT3 $s))/rl_model_200000_steps.zip &
  behaviour ${WT3}_s$s $(final_zip $WT3 $s)
  wait
done
summarize $WT3 "0 1"
# Then 300k -> 400k with Table II's rates, as $W9 for the v1 seeds; the protocol and the disturbances of the 400k models.
WT4=${WT3}_ft_lr
PAIR="1 0" continue_seeds $WT4 $WT3 400000 "$TABLE2_RATES variant:'t' risk_coef:2.0" --keep-buffers 1
for s in 1 0; do behaviour ${WT4}_s$s $(final_zip $WT4 $s) & done
wait
summarize $WT4 "0 1"
# The two risk-neutral DSAC-T 100k models with the fewest protocol failures (seeds 2 and 1: 26 and 43 of 100; seed 2
# the one 100k policy of the schedule above the traffic) continued 100k -> 200k at constant rates; the protocol and
# the disturbances of the 200k models.
WT5=${WT}_200k
PAIR="2 1" continue_seeds $WT5 $WT 200000 "variant:'t'" --keep-buffers 1
for s in 2 1; do behaviour ${WT5}_s$s $(final_zip $WT5 $s) & done
wait
summarize $WT5 "1 2"
# Twenty-sixth session: a LayerNorm after each hidden layer of the critics (critic_layer_norm, new; RLPD's and BRO's
# stabiliser of off-policy critics, not in the papers) on the steering-noise warm-up schedule from scratch to 100k,
# seeds 0-2 and then 3-5, three processes at once on the 2 cores from a frozen copy of the code, against the v1 runs of
# the same seeds and schedule ($WS); the reduced-budget policy_kwargs with the one new key. The protocol and the
# disturbances of the 100k models (here after each group; in the session those of seeds 0-2 ran beside the training
# of seeds 3-5).
WLN=${WS}_ln
LN_KWARGS='policy_kwargs:"dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, critic_layer_norm=True, features_extractor_kwargs=dict(net_arch=[128, 128, 128, 128, 128], activation_fn=nn.GELU, pooling='"'"'sum'"'"'))"'
ln_seeds() {  # ln_seeds STUDY "SEEDS" [HYPERPARAMS...]: the schedule with the LayerNorm critics for the seeds at once,
  # then the protocol and the disturbances of each 100k model (behaviour folders STUDY_s<seed>)
  local study=$1 seeds=$2 s
  shift 2
  SAVE_FREQ=20000 warmup_seeds $study "$seeds" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "$LN_KWARGS" "$@" \
    --keep-buffers 1
  for s in $seeds; do behaviour ${study}_s$s $(final_zip $study $s) & done
  wait
}
for seeds in "0 1 2" "3 4 5"; do ln_seeds $WLN "$seeds"; done
summarize $WLN "0 1 2 3 4 5"
(cd $L && $PY ../../learning.py compare $WS $WLN --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_ln)
# The critics' mean and std at 100k before the buffers' failures: with LayerNorm against v1 (seed 6, the one risk-neutral
# v1 run of this schedule that kept its 100k replay buffer; the runs of seeds 0-5 did not).
CS=(--policy "v1, seed 6=$(dirname $(final_zip $WS 6))/rl_model_100000_steps.zip")
for s in 0 1 2 3 4 5; do
  CS+=(--policy "v1, critic LayerNorm, seed $s=$(dirname $(final_zip $WLN $s))/rl_model_100000_steps.zip")
done
$PY benchmarks/critic_std.py "${CS[@]}" --out $B/critic_std_100k_critic_ln.md
# Then the LayerNorm critics with the risk-averse actor (risk_coef 2) on seeds 0 and 1, both at once, against the v1
# risk_coef 2 runs of the same seeds ($W7) and the LayerNorm runs above: does the risk-averse actor take back the
# failures the LayerNorm policies' lane changes brought? The protocol and the disturbances of the 100k models.
WLN2=${WLN}_risk2.0
ln_seeds $WLN2 "0 1" risk_coef:2.0
summarize $WLN2 "0 1"
# Twenty-seventh session: critic-guided action selection at deployment (sb3-edsac evaluate --critic-candidates K
# --critic-risk k [--critic-spread s --critic-danger-below v]; sb3_edsac/dsac/action_selection.py, not in the papers).
# No training: the protocol of existing models whose actions are chosen among the actor's deterministic action and
# K - 1 draws of its Gaussian (std x s) by the critic's min_i (mu_i - k sigma_i) (with v: only where the actor's own
# action scores below v). The bundled checkpoint (seed 1, 500k) and the four steering-noise seeds at 400k ($W4), each
# also with K = 1 (the actor alone, the reference rerun with the same code), then the bundled checkpoint on the
# checkpoint rule's seeds 100-299 and the LayerNorm 100k seeds ($WLN) with K = 16, k = 4 (the best of the first
# round). Two evaluations at once, from a frozen copy of the code.
critic_sel() {  # critic_sel NAME ZIP K RISK [SPREAD [DANGER]] (SEED0: first episode seed, default 0): 100 episodes
  # -> behaviour/highway_critic_sel_NAME_kK_rRISK[_sSPREAD[_dDANGER]][_seedsSEED0]
  local name=$1 zip=$2 k=$3 r=$4 tag=k$3_r$4 extra=()
  [ -n "${5:-}" ] && { tag=${tag}_s$5; extra+=(--critic-spread "$5"); }
  [ -n "${6:-}" ] && { tag=${tag}_d$6; extra+=(--critic-danger-below "$6"); }
  [ "${SEED0:-0}" != 0 ] && tag=${tag}_seeds$SEED0
  $PY -m sb3_edsac evaluate --policy "${name}_$tag=$zip" --episodes 100 --seed "${SEED0:-0}" --duration 100 --video none \
    --no-plots --critic-candidates "$k" --critic-risk "$r" "${extra[@]}" --quiet --out $B/highway_critic_sel_${name}_$tag
}
CSEL=("ck500k_s1 models/edsac_highway/model.zip")
for s in 6 7 9 8; do CSEL+=("ft400k_s$s $(final_zip $W4 $s)"); done
for v in "1 0" "16 0" "16 2" "64 0 3 15" "64 2 3 15" "16 4" "64 2" "16 8"; do
  for m in "${CSEL[@]}"; do
    critic_sel $m $v &
    [ "$(jobs -r | wc -l)" -ge 2 ] && wait -n
  done
done
wait
for sd in 100 200; do for v in "1 0" "16 4"; do SEED0=$sd critic_sel ${CSEL[0]} $v & done; wait; done
for s in 0 1 2 3 4 5; do
  critic_sel ln100k_s$s $(final_zip $WLN $s) 16 4 &
  [ "$(jobs -r | wc -l)" -ge 2 ] && wait -n
done
critic_sel ln100k_s0 $(final_zip $WLN 0) 1 0  # the K = 1 rerun of one LayerNorm seed: equal to its committed protocol
wait
# The bundled checkpoint with and without the selection (K = 16, k = 4) on the SUMO backend (100 x 100 s) and under the
# test-road steering disturbances (5 seeds per angle), both settings at once.
for v in "1 0" "16 4"; do
  set -- $v
  $PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy "ck500k_s1_k$1_r$2=models/edsac_highway/model.zip" \
    --episodes 100 --duration 100 --video none --no-plots --critic-candidates $1 --critic-risk $2 --quiet \
    --out $B/sumo_critic_sel_ck500k_s1_k$1_r$2 &
done
wait
for v in "1 0" "16 4"; do
  set -- $v
  $PY -m sb3_edsac evaluate --policy "ck500k_s1_k$1_r$2=models/edsac_highway/model.zip" --episodes 1 --duration 10 \
    --disturbance --disturbance-seeds 5 --video none --no-plots --critic-candidates $1 --critic-risk $2 --quiet \
    --out $B/disturbance_test_road_critic_sel_ck500k_s1_k$1_r$2 &
done
wait
# --- Twenty-eighth session: driver guidance (driver_bc_coef lambda: a behaviour-cloning term toward the IDM + MOBIL
# driver's labels, sb3_edsac/driver_guidance.py) on the steering-noise warm-up schedule, from a frozen copy of the
# code. First the Q-filtered term (lambda 1 and 5, seeds 0 and 1, four processes at once): lambda 1 was stopped at
# 15k-20k for compute (records not kept); lambda 5 was stopped at 20k, where its filter had gone silent
# (train/bc_fraction 0.000 / 0.004: the critic scores the actor's own action above the driver's almost everywhere),
# its records to 20k kept. Then the unfiltered term (every labelled sample pulls): lambda 2, seeds 0-5 (two processes
# at once), lambda 5 on seeds 0-2, lambda 0.5 on seed 0, and the schedule without the term rerun on this machine (seeds 0 and 1,
# the same code: the reference measured in the same session); the protocol and the disturbances of the 100k models,
# learning curves and failure rates.
WB=${WS}_bc5
warmup_seeds $WB "0 1" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" driver_bc_coef:5.0  # stopped at 20k
WN=${WS}_bc2.0_nofilter
WR=${WS}_rerun28
for pair in "0 1" "2 3" "4 5"; do
  warmup_seeds $WN "$pair" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" driver_bc_coef:2.0 "driver_bc_filter:'none'"
done
warmup_seeds $WR "0 1" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]"
for c in 5.0 0.5; do
  warmup_run ${WS}_bc${c}_nofilter 0 warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" driver_bc_coef:$c "driver_bc_filter:'none'" &
  sleep 12
done
wait
warmup_seeds ${WS}_bc5.0_nofilter "1 2" warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" driver_bc_coef:5.0 "driver_bc_filter:'none'"
summarize ${WS}_bc5.0_nofilter "0 1 2"
summarize ${WS}_bc0.5_nofilter "0"
summarize $WN "0 1 2 3 4 5"
summarize $WR "0 1"
(cd $L && $PY ../../learning.py compare $WS $WR $WN --seeds 0 1 --until 100000 --out comparison_n3s_driver_guidance)
(cd $L && $PY ../../learning.py compare $WS $WN --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_driver_guidance6)
for s in 0 1 2 3 4 5; do behaviour ${WN}_100k_s$s $(final_zip $WN $s); done
for s in 0 1; do behaviour ${WR}_100k_s$s $(final_zip $WR $s); done
for c in 5.0 0.5; do behaviour ${WS}_bc${c}_nofilter_100k_s0 $(final_zip ${WS}_bc${c}_nofilter 0); done
for s in 1 2; do behaviour ${WS}_bc5.0_nofilter_100k_s$s $(final_zip ${WS}_bc5.0_nofilter $s); done
# --- Twenty-ninth session: driver guidance without the Q-filter, continued (from frozen copies of the code, two
# processes at once, each run followed by its protocol and disturbances): lambda 3 on seeds 0-3 (seeds 4 and 5 were
# dropped for time); lambda 5 with a faster label (and warm-up) driver, the IDM + MOBIL driver with MOBIL's braking
# bound 6 m/s^2 and no keep-right bias (--driver-kwargs; its own protocol first), seeds 0-5; the same with lambda
# ramped from 5 to 1 over env steps 20k-100k (driver_bc_coef_final, driver_bc_decay), seeds 0 and 1. Then the checkpoint rule's 200 more protocol episodes for the
# candidates that passed the return and disturbance measurements, both drivers on those seeds, SUMO's protocol, and
# the bundle of the pick (the fewest failures over 300 episodes).
BSAFE6='{"max_braking_imposed": 6.0, "keep_right_bias": 0.0}'
$PY -m sb3_edsac evaluate --policy "idm_bsafe6=idm" --driver-kwargs "$BSAFE6" --episodes 100 --duration 100 --video none \
  --no-plots --out $B/highway_idm_bsafe6
$PY -m sb3_edsac evaluate --policy "idm_bsafe6=idm" --driver-kwargs "$BSAFE6" --episodes 1 --duration 10 --disturbance \
  --disturbance-seeds 5 --video none --no-plots --out $B/disturbance_test_road_idm_bsafe6
GUIDE=(warmup_steps:20000 "warmup_noise_std:[0.3,0.0]" "driver_bc_filter:'none'")
for pair in "0 1" "2 3"; do warmup_seeds ${WS}_bc3.0_nofilter "$pair" "${GUIDE[@]}" driver_bc_coef:3.0; done
for pair in "0 1" "2 3" "4 5"; do DRIVER_KWARGS=$BSAFE6 warmup_seeds ${WS}_bc5.0_nofilter_bsafe6 "$pair" "${GUIDE[@]}" driver_bc_coef:5.0; done
DRIVER_KWARGS=$BSAFE6 warmup_seeds ${WS}_bc5to1_nofilter_bsafe6 "0 1" "${GUIDE[@]}" driver_bc_coef:5.0 driver_bc_coef_final:1.0 \
  "driver_bc_decay:[20000,100000]"
summarize ${WS}_bc3.0_nofilter "0 1 2 3"
summarize ${WS}_bc5.0_nofilter_bsafe6 "0 1 2 3 4 5"
summarize ${WS}_bc5to1_nofilter_bsafe6 "0 1"
for s in 0 1; do behaviour ${WS}_bc5to1_nofilter_bsafe6_100k_s$s $(final_zip ${WS}_bc5to1_nofilter_bsafe6 $s); done
for s in 0 1 2 3; do behaviour ${WS}_bc3.0_nofilter_100k_s$s $(final_zip ${WS}_bc3.0_nofilter $s); done
for s in 0 1 2 3 4 5; do behaviour ${WS}_bc5.0_nofilter_bsafe6_100k_s$s $(final_zip ${WS}_bc5.0_nofilter_bsafe6 $s); done
(cd $L && $PY ../../learning.py compare $WS ${WS}_bc2.0_nofilter ${WS}_bc3.0_nofilter ${WS}_bc5.0_nofilter_bsafe6 \
  --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_driver_guidance_29)
for s in 0 2; do settle ${WS}_bc3.0_nofilter_100k_s$s $(final_zip ${WS}_bc3.0_nofilter $s); done
settle ${WS}_bc5.0_nofilter_bsafe6_100k_s0 $(final_zip ${WS}_bc5.0_nofilter_bsafe6 0)
$PY -m sb3_edsac evaluate --policy idm --episodes 200 --seed 100 --duration 100 --video none --no-plots --out $B/highway_seeds100_idm
$PY -m sb3_edsac evaluate --policy "idm_bsafe6=idm" --driver-kwargs "$BSAFE6" --episodes 200 --seed 100 --duration 100 \
  --video none --no-plots --out $B/highway_seeds100_idm_bsafe6
for v in "bc3.0_nofilter 2" "bc5.0_nofilter_bsafe6 0"; do
  set -- $v
  $PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy "${WS}_$1_100k_s$2=$(final_zip ${WS}_$1 $2)" --episodes 100 \
    --duration 100 --video none --no-plots --out $B/sumo_${WS}_$1_100k_s$2
done
$PY -m sb3_edsac bundle $(dirname $(final_zip ${WS}_bc5.0_nofilter_bsafe6 0)) --to models/edsac_highway \
  --notes studies/paper_reproduction/checkpoint_notes.md
# --- Thirty-third session: the bundled checkpoint's recipe (lambda 5, label driver b_safe 6) at twice the budget, 200k
# env steps from scratch with a buffer that holds them all; the first 100k are the 100k runs' (seed 0's 100k evaluation
# is the model card's 22,530). Seeds 0-3 two at a time, each followed by its protocol and disturbances (run from a
# frozen copy of the code at commit 93fabe4 into a folder outside the repository, the run records copied here: the
# machine's restarts had deleted the ignored run folders of two earlier tries, models and buffers included). Seeds 0
# and 1 were trained twice: the first training's models were lost to a restart before their protocol ran, so they were
# trained again (thirty-fifth session, same command and code) and the records here are the retraining's. The two
# trainings are not bit-identical (first: competent at 110k / not reached; again: 70k / 90k), most likely from a
# different host CPU; the first training's records are in the git history.
W2=${WS}_bc5.0_nofilter_bsafe6_200k
for pair in "0 1" "2 3"; do
  N_STEPS=200000 KEEP_BUFFERS=1 DRIVER_KWARGS=$BSAFE6 warmup_seeds $W2 "$pair" buffer_size:200001 "${GUIDE[@]}" driver_bc_coef:5.0
done
summarize $W2 "0 1 2 3"
for s in 0 1 2 3; do behaviour ${W2}_s$s $(final_zip $W2 $s); done
for s in 0 1; do settle ${W2}_s$s $(final_zip $W2 $s); done  # 200 more episodes whatever the rule says (seeds 2, 3: thirty-sixth session, below)
# Seed 0: no failure in 300 protocol episodes, 9 of 10 disturbances settled, so a candidate under the checkpoint rule,
# kept with its card so the model outlives the run folder.
$PY -m sb3_edsac bundle $(dirname $(final_zip $W2 0)) --to studies/paper_reproduction/candidates/bsafe6_200k_s0 \
  --notes studies/paper_reproduction/candidates/bsafe6_200k_s0_notes.md
# --- Thirty-fourth session: the label driver's lane-choice lever at a larger bound, MOBIL's braking bound 8 m/s^2 with
# no keep-right bias, 20 protocol episodes (the scout of the bounds 3, 4 and 6 used the same command).
$PY -m sb3_edsac evaluate --policy "idm_bsafe8=idm" --driver-kwargs '{"max_braking_imposed": 8.0, "keep_right_bias": 0.0}' \
  --episodes 20 --duration 100 --video none --no-plots --out $B/highway_idm_bsafe8_20ep
# --- Thirty-sixth session: the tether let go after competence. The 200k models of seeds 0 and 1 (none / 5 protocol
# failures in 300) resumed with their buffers to 300k with lambda ramped from 5 to 0 over 200k-300k, then 100k more
# with lambda 0 (the paper's actor loss), each step followed by the protocol and the disturbances (run from a frozen
# copy of the code at this session's start into a folder outside the repository, the run records copied here).
release() {  # release STUDY FROM_STUDY SEED TOTAL_STEPS FINAL_LAMBDA [more hyper-parameters]: FROM_STUDY's run of SEED
  # resumed to TOTAL_STEPS with lambda ramped from 5 to FINAL_LAMBDA over 200k-DECAY_END (300k unless set; the label
  # driver b_safe 6), then its protocol and disturbances
  local study=$1 from=$2 s=$3 n=$4 final=$5
  shift 5
  resume $study benchmarks/results/$from/edsac/$(run_of benchmarks/results/$from $s) $n $s "${GUIDE[*]} driver_bc_coef:5.0 \
driver_bc_coef_final:$final driver_bc_decay:[200000,${DECAY_END:-300000}] $*" --save-freq 25000 --keep-buffers 1 --warmup-driver idm \
    --driver-kwargs "$BSAFE6"
  behaviour ${study}_s$s $(final_zip $study $s)
}
W3=${W2}_bc5to0_300k
W4=${W2}_bc5to0_400k
for s in 0 1; do
  (release $W3 $W2 $s 300000 0.0 && release $W4 $W3 $s 400000 0.0) &
  sleep 15
done
wait
# The same release with the risk-averse actor (risk_coef 2: the actor climbs min_i (mu_i - 2 sigma_i)), seeds 0 and 1,
# and the risk-neutral release on a third seed (2), beside the SUMO protocol of the 200k seed-0 candidate and the
# checkpoint rule's 200 more protocol episodes of the 200k seeds 2 and 3.
W3R=${W2}_bc5to0_risk2.0_300k
for s in 0 1; do
  release $W3R $W2 $s 300000 0.0 risk_coef:2.0 &
  sleep 15
done
wait
release $W3 $W2 2 300000 0.0 &
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy "${W2}_s0=$(final_zip $W2 0)" --episodes 100 --duration 100 \
  --video none --no-plots --out $B/sumo_${W2}_s0
for s in 2 3; do settle ${W2}_s$s $(final_zip $W2 $s); done
wait
# A partial release, lambda 5 -> 1 over 200k-300k, seeds 0 and 1: how much of the tether a competent policy can lose.
W3P=${W2}_bc5to1_300k
for s in 0 1; do
  release $W3P $W2 $s 300000 1.0 &
  sleep 15
done
wait
summarize $W3 "0 1 2"
summarize $W4 "0 1"
summarize $W3R "0 1"
summarize $W3P "0 1"
# --- Thirty-seventh session: the release made slower, lambda 5 -> 0 over 200k-400k (twice the thirty-sixth session's
# ramp), seeds 0 and 1 from their 200k models; the protocol at 400k (lambda 0) and of the 300k checkpoint (lambda 2.5).
W5=${W2}_bc5to0_over200k_400k
for s in 0 1; do
  DECAY_END=400000 release $W5 $W2 $s 400000 0.0 &
  sleep 15
done
wait
for s in 0 1; do behaviour ${W5}_at300k_s$s $(dirname $(final_zip $W5 $s))/rl_model_300000_steps.zip & done
wait
# The 5 -> 0 release over 200k-300k with Table II's rates (actor 5e-5, critic 8e-5, alpha 1e-4 instead of 3e-4), seeds 0
# and 1: does a slower actor keep the competence while the tether goes?
W6=${W2}_bc5to0_lr_300k
for s in 0 1; do
  release $W6 $W2 $s 300000 0.0 $TABLE2_RATES &
  sleep 15
done
wait
# Seeds 4 and 5 of the 200k recipe (the same command as seeds 0-3, from the frozen code of those runs), each with its
# protocol, disturbances and the 200 more protocol episodes: how many of six seeds end faster than the driver with no
# more failures.
N_STEPS=200000 KEEP_BUFFERS=1 DRIVER_KWARGS=$BSAFE6 warmup_seeds $W2 "4 5" buffer_size:200001 "${GUIDE[@]}" driver_bc_coef:5.0
for s in 4 5; do behaviour ${W2}_s$s $(final_zip $W2 $s) && settle ${W2}_s$s $(final_zip $W2 $s) & done
wait
summarize $W2 "0 1 2 3 4 5"
summarize $W5 "0 1"
summarize $W6 "0 1"
# --- Thirty-eighth session: a faster teacher and a safety shield.
# (1) The IDM + MOBIL driver with one lane of lookahead (lookahead_lanes: from lane 0 it sees lane 2's 120 km/h through
# lane 1), scouted on 20 protocol episodes per setting (behaviour/driver_lookahead_scout_20ep.md, the same command with
# --episodes 20), the bounds 8 and 12 over 100; the bound 12 with the lookahead, the fastest without a failure, as the
# label and warm-up driver of the bundled recipe (lambda 5, 200k env steps from scratch, seeds 0 and 1), each run's
# 100k checkpoint and final model through the protocol and the disturbances.
LA8='{"max_braking_imposed": 8.0, "keep_right_bias": 0.0, "lookahead_lanes": 1}'
LA12='{"max_braking_imposed": 12.0, "keep_right_bias": 0.0, "lookahead_lanes": 1}'
$PY -m sb3_edsac evaluate --policy "idm_la1_bsafe8=idm" --driver-kwargs "$LA8" --episodes 100 --duration 100 --video none \
  --no-plots --out $B/highway_idm_la1_bsafe8
$PY -m sb3_edsac evaluate --policy "idm_la1_bsafe12=idm" --driver-kwargs "$LA12" --episodes 100 --duration 100 --video none \
  --no-plots --out $B/highway_idm_la1_bsafe12
WL=${WS}_bc5.0_nofilter_la1bsafe12_200k
N_STEPS=200000 KEEP_BUFFERS=1 DRIVER_KWARGS=$LA12 warmup_seeds $WL "0 1" buffer_size:200001 "${GUIDE[@]}" driver_bc_coef:5.0
for s in 0 1; do
  behaviour ${WL}_s$s $(final_zip $WL $s)
  behaviour ${WL}_at100k_s$s $(dirname $(final_zip $WL $s))/rl_model_100000_steps.zip
done
summarize $WL "0 1"
# (2) The committed policies and the 400k releases through the safety shield (edsac_envs.shield, --shield: lane-line
# crossings held back where they would break the 3 s rule, leave the road or enter an unsafe gap, IDM's braking where
# the leader demands it); their unshielded protocols are above.
shielded() {  # shielded NAME ZIP: the protocol (100 x 100 s, seeds 0-99) through the shield
  $PY -m sb3_edsac evaluate --policy "$1=$2" --shield --episodes 100 --duration 100 --video none --no-plots --out $B/highway_$1
}
shielded ft_lr_700k_s0_shield studies/paper_reproduction/candidates/ft_lr_700k_s0/model.zip
shielded risk2_400k_s9_shield studies/paper_reproduction/candidates/risk2_400k_s9/model.zip
shielded bundled_checkpoint_shield models/edsac_highway/model.zip
for s in 0 1; do shielded ${W4}_s${s}_shield $(final_zip $W4 $s); done
# Held out from the shield's design (its second version was made from the first's failures on seeds 0-99 of the
# lambda-0 release of seed 0): 200 more protocol episodes (seeds 100-299) of that policy and of the 700k candidate,
# through the shield, and the 700k candidate's SUMO protocol.
shielded_more() {  # shielded_more NAME ZIP: seeds 100-299 through the shield
  $PY -m sb3_edsac evaluate --policy "$1=$2" --shield --episodes 200 --seed 100 --duration 100 --video none --no-plots \
    --out $B/highway_seeds100_$1
}
shielded_more ft_lr_700k_s0_shield studies/paper_reproduction/candidates/ft_lr_700k_s0/model.zip
shielded_more ${W4}_s0_shield $(final_zip $W4 0)
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy "ft_lr_700k_s0_shield=studies/paper_reproduction/candidates/ft_lr_700k_s0/model.zip" \
  --shield --episodes 100 --duration 100 --video none --no-plots --out $B/sumo_ft_lr_700k_s0_shield

# --- Thirty-ninth session. (1) Driver guidance with lambda 2 (the twenty-eighth session's weight: five of six seeds
# competent within 100k with the env's driver) and the faster label / warm-up driver above (b_safe 12, lookahead 1, no
# keep-right bias), 100k env steps from scratch, seeds 0-5 (two at a time, frozen code), each final model through the
# protocol and the test-road disturbances; the curves next to the same schedule with the env's driver (lambda 2), the
# bundled checkpoint's recipe (lambda 5, b_safe 6) and no term.
W2L=${WS}_bc2.0_nofilter_la1bsafe12
for pair in "0 1" "2 3" "4 5"; do DRIVER_KWARGS=$LA12 warmup_seeds $W2L "$pair" "${GUIDE[@]}" driver_bc_coef:2.0; done
for s in 0 1 2 3 4 5; do behaviour ${W2L}_100k_s$s $(final_zip $W2L $s); done
summarize $W2L "0 1 2 3 4 5"
(cd $L && $PY ../../learning.py compare $WS ${WS}_bc2.0_nofilter ${WS}_bc5.0_nofilter_bsafe6 $W2L \
  --seeds 0 1 2 3 4 5 --until 100000 --out comparison_n3s_driver_guidance_39)
# (2) Training through the shield (edsac_envs.shielded_env.ShieldedEnv as rl_zoo3's env_wrapper; penalties per step at
# which a correction acted: steer back 100, braking trim 10, raw reward units): the 700k candidate fine-tuned 50k env
# steps through it and, the control, 50k without it; both from the candidate's model (-i: a new step counter and an
# empty buffer, the IDM + MOBIL driver drives the first 2k env steps, then the policy acts and the updates start) with
# the candidate's settings (Table II's start rates as constants). Each without the shield, the first also through it.
FT=(--conf-file zoo_configs/reduced_budget/edsac.yml -n 50000 --seed 0 --fixed-seed-eval 5000 --verbose 0
  -i studies/paper_reproduction/candidates/ft_lr_700k_s0/model.zip --save-freq 25000 --warmup-driver idm --hyperparams
  target_entropy:-1.0 buffer_size:50001 warmup_steps:2000 $TABLE2_RATES)
SHIELD_P="env_wrapper:{'edsac_envs.shielded_env.ShieldedEnv': {'penalties': {'steer': 100.0, 'acc': 10.0}}}"
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 -f benchmarks/results/ft700k_shield_p100_10_50k "${FT[@]}" "$SHIELD_P"
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 -f benchmarks/results/ft700k_plain_50k "${FT[@]}"
for st in ft700k_shield_p100_10_50k ft700k_plain_50k; do
  $PY -m sb3_edsac evaluate --policy "$st=$(ls benchmarks/results/$st/edsac/*/edsac-Highway-v0.zip)" --episodes 100 \
    --duration 100 --video none --no-plots --out $B/highway_$st
done
shielded ft700k_shield_p100_10_50k_shield $(ls benchmarks/results/ft700k_shield_p100_10_50k/edsac/*/edsac-Highway-v0.zip)
# The second arm: through the shield without penalties (the learner may lean on it), the same start and settings.
$PY -m sb3_edsac train --algo edsac --env edsac/Highway-v0 -f benchmarks/results/ft700k_shield_p0_50k "${FT[@]}" \
  "env_wrapper:'edsac_envs.shielded_env.ShieldedEnv'"
Z0=$(ls benchmarks/results/ft700k_shield_p0_50k/edsac/*/edsac-Highway-v0.zip)
$PY -m sb3_edsac evaluate --policy "ft700k_shield_p0_50k=$Z0" --episodes 100 --duration 100 --video none --no-plots \
  --out $B/highway_ft700k_shield_p0_50k
shielded ft700k_shield_p0_50k_shield $Z0
shielded ft700k_plain_50k_shield $(ls benchmarks/results/ft700k_plain_50k/edsac/*/edsac-Highway-v0.zip)  # the control through it
# (3) The two fastest lambda-2 policies of (1) through the shield.
for s in 4 5; do shielded ${W2L}_100k_s${s}_shield $(final_zip $W2L $s); done
for s in 4 5; do shielded_more ${W2L}_100k_s${s}_shield $(final_zip $W2L $s); done  # held out: seeds 100-299
