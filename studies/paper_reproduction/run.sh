#!/usr/bin/env bash
# Every training and evaluation run of the reduced-budget reproduction, as they were run (one process per core;
# OMP_NUM_THREADS=1 matters: two torch threads per process on 2 shared cores made every run ~4x slower).
# Runs write into benchmarks/results/learning/<study>/seed_<k>/ and resume with --resume; add seeds to extend.
# Then ./report.sh rebuilds the figures and tables. Expect ~25 min per E-DSAC run of 100k env steps on one core.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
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
# 3./4. Driving behaviour and steering disturbances (paper Sec. IV-D, Experiment 2): the final E-DSAC and DSAC
# policies (each the best final fixed-seed return of its seeds: E-DSAC seed 2, DSAC seed 1), the rule-based drivers.
B=studies/paper_reproduction/behaviour
# The E-DSAC seed-2 model at 100k env steps is the bundled checkpoint as of commit c96c9aa (its seed folder went on to 200k).
V1=$(mktemp -d)/edsac_v1_seed2_100k.zip
git show c96c9aa:models/edsac_highway/model.zip > "$V1"
$PY -m sb3_edsac evaluate --policy edsac="$V1" --policy dsac=$L/dsac_fp/seed_1/model.zip \
  --policy rule --episodes 100 --duration 100 --disturbance --disturbance-seeds 5 --video none --out $B/highway
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy edsac="$V1" --policy rule \
  --episodes 100 --duration 100 --video none --out $B/sumo
# The learning benchmark's n-step knob (5-step returns, the bundled checkpoint since): the same protocol.
for s in ${SEEDS} 3; do $PY benchmarks/learning.py run --out $L/edsac_v1_nstep5 --seed "$s" --steps 100000 --n-steps 5; done
for s in $SEEDS; do $PY benchmarks/learning.py run --out $L/dsac_fp_nstep5 --algo dsac --seed "$s" --steps 100000 --n-steps 5; done
$PY -m sb3_edsac evaluate --policy edsac_n5_s0=$L/edsac_v1_nstep5/seed_0/model.zip \
  --policy edsac_n5_s1=$L/edsac_v1_nstep5/seed_1/model.zip --episodes 100 --duration 100 --disturbance \
  --disturbance-seeds 5 --video none --out $B/highway_nstep5
$PY -m sb3_edsac evaluate --env edsac/SumoHighway-v0 --policy edsac_n5=models/edsac_highway/model.zip --policy rule \
  --episodes 100 --duration 100 --video none --out $B/sumo_nstep5
