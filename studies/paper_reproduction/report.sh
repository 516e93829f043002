#!/usr/bin/env bash
# Figures and tables of the study from the committed run folders (no training, about a minute):
# each comparison of runs.json at its budget, final return = mean of the last 5 evaluations.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
$PY -m sb3_edsac plot --study studies/paper_reproduction/runs.json -o studies/paper_reproduction/figures --format png \
  --last-k 5 --ylim -60000 30000
# The protocol and disturbance table of the zoo target entropy -1 runs per 100k env steps (committed CSVs).
B=studies/paper_reproduction/behaviour
ROWS=(--protocol "IDM + MOBIL=$B/highway_headway:idm" --disturbance "IDM + MOBIL=$B/disturbance_test_road:idm"
  --protocol "previous checkpoint (100k)=$B/highway_headway:checkpoint" --disturbance "previous checkpoint (100k)=$B/disturbance_test_road:edsac")
for k in 100 200 300 400 500; do
  for s in 0 1 2 3; do
    if [ "$k$s" = 2000 ]; then  # seed 0 at 200k: the final model of the 200k run (zoo_te1_200k), measured earlier
      ROWS+=(--protocol "seed 0, 200k=$B/highway_nstep5_te1_long:te1_200k_s0" --disturbance "seed 0, 200k=$B/disturbance_test_road_te1_200k:edsac_te1_200k")
    elif [ -d "$B/highway_zoo_te1_${k}k_s$s" ]; then
      ROWS+=(--protocol "seed $s, ${k}k=$B/highway_zoo_te1_${k}k_s$s" --disturbance "seed $s, ${k}k=$B/disturbance_test_road_zoo_te1_${k}k_s$s")
    fi
  done
done
$PY benchmarks/protocol_table.py "${ROWS[@]}" --intervals --out $B/zoo_te1_budget.md
# The same columns on the SUMO backend (the SUMO driver and the checkpoint from sumo_te1_200k).
$PY benchmarks/protocol_table.py --protocol "SUMO driver=$B/sumo_te1_200k:sumo" \
  --protocol "previous checkpoint (100k)=$B/sumo_te1_200k:checkpoint" --protocol "seed 0, 500k=$B/sumo_zoo_te1_500k_s0" \
  --protocol "seed 2, 400k=$B/sumo_zoo_te1_400k_s2" --protocol "seed 0, 700k, Table II rates=$B/sumo_ft_lr_700k_s0" \
  --protocol "seed 1, 500k (bundled checkpoint until the twenty-ninth session)=$B/sumo_zoo_te1_500k_s1" \
  --protocol "driver guidance lambda 5, label driver b_safe 6, seed 0, 100k (bundled checkpoint)=$B/sumo_zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_100k_s0" \
  --protocol "driver guidance lambda 5, label driver b_safe 6, seed 0, 200k (candidate)=$B/sumo_zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_s0" \
  --out $B/sumo_zoo_te1.md
# The fine-tuning knobs from the 500k checkpoints to 600k (ninth session): no knob (the control),
# Table II's rates, more rightmost-lane starts.
FT=(--protocol "IDM + MOBIL=$B/highway_headway:idm" --disturbance "IDM + MOBIL=$B/disturbance_test_road:idm")
for s in 0 2; do
  FT+=(--protocol "seed $s, 500k=$B/highway_zoo_te1_500k_s$s" --disturbance "seed $s, 500k=$B/disturbance_test_road_zoo_te1_500k_s$s")
done
for knob in "plain:no knob" "lr:Table II rates" "lane0:rightmost start 1/2"; do
  for s in 0 2; do
    FT+=(--protocol "seed $s, 600k, ${knob#*:}=$B/highway_ft_${knob%%:*}_600k_s$s"
      --disturbance "seed $s, 600k, ${knob#*:}=$B/disturbance_test_road_ft_${knob%%:*}_600k_s$s")
  done
done
for k in 700 800; do  # Table II's rates, 100k and 200k more
  for s in 0 2; do
    FT+=(--protocol "seed $s, ${k}k, Table II rates=$B/highway_ft_lr_${k}k_s$s"
      --disturbance "seed $s, ${k}k, Table II rates=$B/disturbance_test_road_ft_lr_${k}k_s$s")
  done
done
for s in 1 3; do  # tenth session: two more seeds, at 500k and with Table II's rates to 600k
  if [ -d "$B/highway_zoo_te1_500k_s$s" ]; then
    FT+=(--protocol "seed $s, 500k=$B/highway_zoo_te1_500k_s$s" --disturbance "seed $s, 500k=$B/disturbance_test_road_zoo_te1_500k_s$s")
  fi
  if [ -d "$B/highway_ft_plain_600k_s$s" ]; then
    FT+=(--protocol "seed $s, 600k, no knob=$B/highway_ft_plain_600k_s$s"
      --disturbance "seed $s, 600k, no knob=$B/disturbance_test_road_ft_plain_600k_s$s")
  fi
  if [ -d "$B/highway_ft_lr_600k_s$s" ]; then
    FT+=(--protocol "seed $s, 600k, Table II rates=$B/highway_ft_lr_600k_s$s"
      --disturbance "seed $s, 600k, Table II rates=$B/disturbance_test_road_ft_lr_600k_s$s")
  fi
done
$PY benchmarks/protocol_table.py "${FT[@]}" --intervals --out $B/zoo_te1_finetune.md
SETTLED=()  # (thirty-third session) the 200k runs of the bundled checkpoint's recipe: both halves of each one's 300
for s in 0 1 2 3 4 5; do
  n=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_s$s
  [ -d "$B/highway_seeds100_$n" ] && SETTLED+=(
    --protocol "driver guidance lambda 5, label driver b_safe 6, seed $s, 200k, seeds 0-99=$B/highway_$n"
    --protocol "driver guidance lambda 5, label driver b_safe 6, seed $s, 200k, seeds 100-299=$B/highway_seeds100_$n")
done
# The 500k checkpoints from random start lanes, and the checkpoint rule's settling run on seeds 100-299.
$PY benchmarks/protocol_table.py --protocol "seed 0, 500k, rightmost lane=$B/highway_zoo_te1_500k_s0" \
  --protocol "seed 0, 500k, random lane=$B/highway_zoo_te1_500k_s0_random_lane" \
  --protocol "seed 2, 500k, rightmost lane=$B/highway_zoo_te1_500k_s2" \
  --protocol "seed 2, 500k, random lane=$B/highway_zoo_te1_500k_s2_random_lane" --out $B/zoo_te1_start_lane.md
$PY benchmarks/protocol_table.py --protocol "previous checkpoint (100k), seeds 0-99=$B/highway_headway:checkpoint" \
  --protocol "previous checkpoint (100k), seeds 100-299=$B/highway_seeds100_checkpoint" \
  --protocol "seed 0, 600k, no knob, seeds 0-99=$B/highway_ft_plain_600k_s0" \
  --protocol "seed 0, 600k, no knob, seeds 100-299=$B/highway_seeds100_ft_plain_600k_s0" \
  --protocol "seed 0, 700k, Table II rates, seeds 0-99=$B/highway_ft_lr_700k_s0" \
  --protocol "seed 0, 700k, Table II rates, seeds 100-299=$B/highway_seeds100_ft_lr_700k_s0" \
  --protocol "seed 1, 500k (bundled from the tenth to the twenty-ninth session), seeds 0-99=$B/highway_zoo_te1_500k_s1" \
  --protocol "seed 1, 500k (bundled from the tenth to the twenty-ninth session), seeds 100-299=$B/highway_seeds100_zoo_te1_500k_s1" \
  --protocol "steering-noise seed 7, 400k, Table II rates, seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_300k_ft_lr_s7" \
  --protocol "steering-noise seed 7, 400k, Table II rates, seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_300k_ft_lr_s7" \
  --protocol "steering-noise seed 9, 400k, Table II rates, risk_coef 2, seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0_s9" \
  --protocol "steering-noise seed 9, 400k, Table II rates, risk_coef 2, seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0_s9" \
  --protocol "steering-noise seed 1, 100k, DSAC-T, risk_coef 2, seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_t_risk2.0_100k_s1" \
  --protocol "steering-noise seed 1, 100k, DSAC-T, risk_coef 2, seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_t_risk2.0_100k_s1" \
  --protocol "IDM + MOBIL, seeds 0-99=$B/highway_headway:idm" \
  --protocol "IDM + MOBIL, seeds 100-299=$B/highway_seeds100_idm" \
  --protocol "IDM + MOBIL, b_safe 6, no keep-right bias, seeds 0-99=$B/highway_idm_bsafe6" \
  --protocol "IDM + MOBIL, b_safe 6, no keep-right bias, seeds 100-299=$B/highway_seeds100_idm_bsafe6" \
  --protocol "driver guidance lambda 3, seed 0, 100k, seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_bc3.0_nofilter_100k_s0" \
  --protocol "driver guidance lambda 3, seed 0, 100k, seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_bc3.0_nofilter_100k_s0" \
  --protocol "driver guidance lambda 3, seed 2, 100k, seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_bc3.0_nofilter_100k_s2" \
  --protocol "driver guidance lambda 3, seed 2, 100k, seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_bc3.0_nofilter_100k_s2" \
  --protocol "driver guidance lambda 5, label driver b_safe 6, seed 0, 100k (bundled now), seeds 0-99=$B/highway_zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_100k_s0" \
  --protocol "driver guidance lambda 5, label driver b_safe 6, seed 0, 100k (bundled now), seeds 100-299=$B/highway_seeds100_zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_100k_s0" \
  "${SETTLED[@]}" --out $B/checkpoint_rule_300_episodes.md
# One update per env step (train_freq 1, eleventh session) at 100k env steps, next to the 500k runs' (train_freq 4) at
# the same env steps (100k) and at about the same updates (400k).
TF=(--protocol "IDM + MOBIL=$B/highway_headway:idm" --disturbance "IDM + MOBIL=$B/disturbance_test_road:idm")
# (train_freq 4's seed 1 at 100k was measured before the protocol had the headway columns: not in this table.)
for k in "100 25" "400 100"; do
  set -- $k
  for s in 0 2; do
    TF+=(--protocol "train_freq 4, seed $s, ${1}k ($2k updates)=$B/highway_zoo_te1_${1}k_s$s"
      --disturbance "train_freq 4, seed $s, ${1}k ($2k updates)=$B/disturbance_test_road_zoo_te1_${1}k_s$s")
  done
done
for s in 0 1 2; do
  TF+=(--protocol "train_freq 1, seed $s, 100k (98k updates)=$B/highway_zoo_te1_tf1_100k_s$s"
    --disturbance "train_freq 1, seed $s, 100k (98k updates)=$B/disturbance_test_road_zoo_te1_tf1_100k_s$s")
done
$PY benchmarks/protocol_table.py "${TF[@]}" --intervals --out $B/zoo_te1_tf1.md
# Warm-up by the IDM + MOBIL driver (twelfth session): its first 20k or 50k of the 100k env steps, seeds 0-3, next to the
# runs without it (train_freq 4 at 100k; seeds 1 and 3 rerun to 100k in the fifteenth session), and the 20k warm-up
# with noise on the driver's actions (warmup_noise_std 0.3, fourteenth and fifteenth sessions), the hand-over per episode
# and the random start before the driver (sixteenth session).
WU=(--protocol "IDM + MOBIL=$B/highway_headway:idm" --disturbance "IDM + MOBIL=$B/disturbance_test_road:idm")
for s in 0 1 2 3; do
  case $s in 1 | 3) r=rerun_ ;; *) r= ;; esac  # seeds 1 and 3: the reruns (the 500k runs kept no 100k model of them)
  WU+=(--protocol "no warm-up, seed $s, 100k=$B/highway_zoo_te1_100k_${r}s$s" --disturbance "no warm-up, seed $s, 100k=$B/disturbance_test_road_zoo_te1_100k_${r}s$s")
done
for wl in "wu20k:driver warm-up 20k" "wu50k:driver warm-up 50k" "wu20k_n3:noisy driver warm-up 20k" \
  "wu20k_n3s:steering-noise driver warm-up 20k" "ho40k:driver hand-over 40k" "rs2k_wu20k:random 2k, then driver 20k" \
  "wu20k_n3s_te4:steering-noise warm-up, target entropy -1 to -4" "wu20k_n3s_cos:steering-noise warm-up, rates cos 3e-4 to 3e-5" \
  "wu20k_n3s_cos_g995:steering-noise warm-up, rates cos, gamma 0.995"; do
  wu=${wl%%:*} label=${wl#*:}
  for s in 0 1 2 3 4 5 6 7 8 9; do
    [ -d "$B/highway_zoo_te1_${wu}_100k_s$s" ] || continue  # a row only for the seeds measured
    WU+=(--protocol "$label, seed $s, 100k=$B/highway_zoo_te1_${wu}_100k_s$s"
      --disturbance "$label, seed $s, 100k=$B/disturbance_test_road_zoo_te1_${wu}_100k_s$s")
  done
done
$PY benchmarks/protocol_table.py "${WU[@]}" --intervals --off-road --out $B/zoo_te1_warmup.md
# best_model.zip (the zoo's EvalCallback pick: the best mean of 5 episodes every 20k) next to the 100k model of the
# same run, where the two differ (seventeenth session).
BM=()
for rs in "zoo_te1_100k 3 zoo_te1_100k_rerun_s3" "zoo_te1_wu20k_n3 1" "zoo_te1_wu20k_n3 2" "zoo_te1_wu20k_n3 3" "zoo_te1_wu20k_n3s 0" \
  "zoo_te1_wu20k_n3s 1" "zoo_te1_ho40k 1" "zoo_te1_ho40k 2" "zoo_te1_rs2k_wu20k 0" "zoo_te1_rs2k_wu20k 2" "zoo_te1_rs2k_wu20k 3"; do
  set -- $rs
  final=${3:-${1}_100k_s$2}  # the 100k model's folder name (the no-warm-up seed 3: its rerun)
  BM+=(--protocol "$1, seed $2, 100k=$B/highway_$final" --disturbance "$1, seed $2, 100k=$B/disturbance_test_road_$final"
    --protocol "$1, seed $2, best_model=$B/highway_${1}_best_s$2" --disturbance "$1, seed $2, best_model=$B/disturbance_test_road_${1}_best_s$2")
done
$PY benchmarks/protocol_table.py "${BM[@]}" --off-road --out $B/zoo_te1_best_model.md
# A checkpoint chosen per run by 20 protocol episodes on held-out seeds (5000-5019, sb3-edsac select,
# eighteenth session) next to the 100k model of the same run, both on the protocol's seeds 0-99.
SEL=()
for run in "zoo_te1_wu20k_n3s_cos 2" "zoo_te1_wu20k_n3s_cos 3" "zoo_te1_wu20k_n3s_cos 4" "zoo_te1_wu20k_n3s_cos 5" \
  "zoo_te1_wu20k_n3s_cos_g995 0" "zoo_te1_wu20k_n3s_cos_g995 1" "zoo_te1_wu20k_n3s 6" "zoo_te1_wu20k_n3s 7"; do
  set -- $run
  SEL+=(--protocol "$1, seed $2, 100k=$B/highway_$1_100k_s$2" --disturbance "$1, seed $2, 100k=$B/disturbance_test_road_$1_100k_s$2")
  [ -d "$B/highway_$1_sel_s$2" ] || continue  # the pick was the 100k model
  SEL+=(--protocol "$1, seed $2, held-out pick=$B/highway_$1_sel_s$2"
    --disturbance "$1, seed $2, held-out pick=$B/disturbance_test_road_$1_sel_s$2")
done
$PY benchmarks/protocol_table.py "${SEL[@]}" --off-road --out $B/zoo_te1_selection.md
# The steering-noise seeds 6 and 7 continued to 300k (nineteenth session): the 300k models and the checkpoints picked by
# sb3-edsac select --rule faster from 120k on; then the same seeds after 100k more with Table II's rates. Seeds 8 and 9
# (twentieth session): the same schedule from scratch, no picks.
S3=()
for s in 6 7 8 9; do
  for row in "300k=zoo_te1_wu20k_n3s_300k_s$s" "held-out pick=zoo_te1_wu20k_n3s_300k_sel_s$s" \
    "400k, Table II rates=zoo_te1_wu20k_n3s_300k_ft_lr_s$s" "Table II rates, held-out pick=zoo_te1_wu20k_n3s_300k_ft_lr_sel_s$s"; do
    [ -d "$B/highway_${row#*=}" ] || continue  # a pick that was the run's final model
    S3+=(--protocol "seed $s, ${row%%=*}=$B/highway_${row#*=}" --disturbance "seed $s, ${row%%=*}=$B/disturbance_test_road_${row#*=}")
  done
done
$PY benchmarks/protocol_table.py "${S3[@]}" --off-road --out $B/zoo_te1_300k_selection.md
# Failures per 100 s driven (twentieth session): the training episodes over the last env steps before a model, the
# fixed-seed evaluations over the same steps and the model's protocol, for every run whose model has a protocol folder.
run_dir() {  # run_dir STUDY SEED: the run folder of that seed under benchmarks/results/STUDY
  echo benchmarks/results/$1/edsac/$($PY -c "import json, pathlib, sys; print(next(p.parent.name for p in
    sorted(pathlib.Path(sys.argv[1]).glob('edsac/*/sb3_edsac_run.json')) if json.loads(p.read_text())['seed'] == int(sys.argv[2])))" \
    benchmarks/results/$1 $2)
}
failure_rates() {  # failure_rates START END OUT "STUDY SEED PROTOCOL_FOLDER" ...: one table of those runs over the window
  local start=$1 end=$2 out=$3 rows=() r
  shift 3
  for r in "$@"; do
    set -- $r
    [ -d "$B/$3" ] && rows+=("$(run_dir $1 $2)=$B/$3")
  done
  $PY benchmarks/failure_rates.py --window $start $end "${rows[@]}" --out $B/$out
}
study_failure_rates() {  # study_failure_rates START END OUT STUDY "SEEDS": failure_rates of those seeds' runs of STUDY,
  # each with its protocol folder highway_STUDY_s<seed>
  local start=$1 end=$2 out=$3 study=$4 rows=() s
  for s in $5; do rows+=("$study $s highway_${study}_s$s"); done
  failure_rates $start $end $out "${rows[@]}"
}
behaviour_rows() {  # behaviour_rows PREFIX "LABEL=NAME"...: append to BR the --protocol / --disturbance pair of each
  # behaviour folder NAME that exists (highway_NAME, disturbance_test_road_NAME), labelled "PREFIX, LABEL"
  local prefix=$1 row
  shift
  for row in "$@"; do
    [ -d "$B/highway_${row#*=}" ] || continue
    BR+=(--protocol "$prefix, ${row%%=*}=$B/highway_${row#*=}" --disturbance "$prefix, ${row%%=*}=$B/disturbance_test_road_${row#*=}")
  done
}
FR=()
for s in 0 1 2 3 4 5 6 7 8 9; do FR+=("zoo_te1_wu20k_n3s $s highway_zoo_te1_wu20k_n3s_100k_s$s"); done
for s in 0 1 2 3 4 5; do FR+=("zoo_te1_wu20k_n3s_cos $s highway_zoo_te1_wu20k_n3s_cos_100k_s$s"); done
for s in 0 1; do FR+=("zoo_te1_wu20k_n3s_cos_g995 $s highway_zoo_te1_wu20k_n3s_cos_g995_100k_s$s"); done
for st in wu20k wu20k_n3 wu20k_n3s_te4 ho40k rs2k_wu20k wu50k; do
  for s in 0 1 2 3; do FR+=("zoo_te1_$st $s highway_zoo_te1_${st}_100k_s$s"); done
done
for s in 0 1 2; do FR+=("zoo_te1_tf1 $s highway_zoo_te1_tf1_100k_s$s"); done
FR+=("zoo_te1_500k 0 highway_zoo_te1_100k_s0" "zoo_te1_500k 2 highway_zoo_te1_100k_s2" "zoo_te1_100k 1 highway_zoo_te1_100k_rerun_s1"
  "zoo_te1_100k 3 highway_zoo_te1_100k_rerun_s3")
failure_rates 80000 100000 failure_rates_100k.md "${FR[@]}"
FR=()
for s in 0 1 2 3; do FR+=("zoo_te1_500k $s highway_zoo_te1_500k_s$s"); done
failure_rates 400000 500000 failure_rates_500k.md "${FR[@]}"
FR=()
for s in 0 1 2 3; do FR+=("zoo_te1_ft_lr $s highway_ft_lr_600k_s$s" "zoo_te1_ft_plain $s highway_ft_plain_600k_s$s"); done
failure_rates 500000 600000 failure_rates_600k.md "${FR[@]}"
FR=()
for s in 6 7 8 9; do FR+=("zoo_te1_wu20k_n3s_300k $s highway_zoo_te1_wu20k_n3s_300k_s$s"); done
failure_rates 200000 300000 failure_rates_n3s_300k.md "${FR[@]}"
FR=()
for s in 6 7 8 9; do FR+=("zoo_te1_wu20k_n3s_300k_ft_lr $s highway_zoo_te1_wu20k_n3s_300k_ft_lr_s$s"); done
failure_rates 300000 400000 failure_rates_n3s_400k.md "${FR[@]}"
# (critic_std_*.md, the critic's mean and std before the replay buffer's failures, are made by run.sh: they read the
# checkpoints' replay buffers, which are not committed.)
# risk_coef 2 (twenty-first session): the same 300k models, 300k -> 400k with Table II's rates as above, the actor on
# min_i (mu_i - 2 sigma_i) instead of min_i mu_i; next to the risk-neutral 400k models of the same seeds; risk_coef 5 on
# seeds 6 and 7.
BR=()
for s in 6 7 8 9; do
  behaviour_rows "seed $s" "400k, Table II rates=zoo_te1_wu20k_n3s_300k_ft_lr_s$s" \
    "400k, Table II rates, risk_coef 2=zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0_s$s" \
    "400k, Table II rates, risk_coef 5=zoo_te1_wu20k_n3s_300k_ft_lr_risk5.0_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --off-road --out $B/zoo_te1_risk.md
FR=()
for s in 6 7 8 9; do FR+=("zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0 $s highway_zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0_s$s"); done
failure_rates 300000 400000 failure_rates_n3s_400k_risk.md "${FR[@]}"
FR=()
for s in 6 7; do FR+=("zoo_te1_wu20k_n3s_300k_ft_lr_risk5.0 $s highway_zoo_te1_wu20k_n3s_300k_ft_lr_risk5.0_s$s"); done
failure_rates 300000 400000 failure_rates_n3s_400k_risk5.md "${FR[@]}"
# risk_coef 2 from the first update (twenty-second session): the steering-noise warm-up schedule to 100k, seeds 0-5,
# next to the risk-neutral 100k models of the same seeds and schedule; failure rates over 80k-100k.
BR=()
for s in 0 1 2 3 4 5; do
  behaviour_rows "seed $s" "100k=zoo_te1_wu20k_n3s_100k_s$s" "100k, risk_coef 2 from the start=zoo_te1_wu20k_n3s_risk2.0_100k_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_risk_scratch.md
FR=()
for s in 0 1 2 3 4 5; do
  FR+=("zoo_te1_wu20k_n3s $s highway_zoo_te1_wu20k_n3s_100k_s$s" "zoo_te1_wu20k_n3s_risk2.0 $s highway_zoo_te1_wu20k_n3s_risk2.0_100k_s$s")
done
failure_rates 80000 100000 failure_rates_100k_risk.md "${FR[@]}"
failure_rates 20000 100000 failure_rates_20k_100k_risk.md "${FR[@]}"  # the training failures after the driver's 20k
# The risk-averse seeds 1 and 3 continued to 300k and 400k (twenty-third session), beside their 100k models; failure
# rates over 200k-300k and 300k-400k, the windows of the risk-neutral seeds 6-9's tables above.
BR=()
for s in 1 3; do
  behaviour_rows "seed $s" "100k, risk_coef 2 from the start=zoo_te1_wu20k_n3s_risk2.0_100k_s$s" \
    "300k, risk_coef 2 from the start=zoo_te1_wu20k_n3s_risk2.0_300k_s$s" \
    "400k, Table II rates, risk_coef 2 from the start=zoo_te1_wu20k_n3s_risk2.0_300k_ft_lr_s$s"
done
for s in 6 7 8 9; do  # the risk-neutral reference: the same schedule's 300k and 400k models
  behaviour_rows "seed $s" "300k=zoo_te1_wu20k_n3s_300k_s$s" "400k, Table II rates=zoo_te1_wu20k_n3s_300k_ft_lr_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_risk_scratch_400k.md
study_failure_rates 200000 300000 failure_rates_n3s_300k_risk_scratch.md zoo_te1_wu20k_n3s_risk2.0_300k "1 3"
study_failure_rates 300000 400000 failure_rates_n3s_400k_risk_scratch.md zoo_te1_wu20k_n3s_risk2.0_300k_ft_lr "1 3"
# DSAC-T on the same schedule to 100k (twenty-fourth session), risk-neutral and with risk_coef 2, seeds 0-2, next to
# the DSAC-v1 runs of the same seeds; failure rates over 80k-100k.
BR=()
for s in 0 1 2; do
  behaviour_rows "seed $s, 100k" "v1=zoo_te1_wu20k_n3s_100k_s$s" "v1, risk_coef 2=zoo_te1_wu20k_n3s_risk2.0_100k_s$s" \
    "DSAC-T=zoo_te1_wu20k_n3s_t_100k_s$s" "DSAC-T, risk_coef 2=zoo_te1_wu20k_n3s_t_risk2.0_100k_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_dsac_t.md
FR=()
for s in 0 1 2; do
  FR+=("zoo_te1_wu20k_n3s_t $s highway_zoo_te1_wu20k_n3s_t_100k_s$s" "zoo_te1_wu20k_n3s_t_risk2.0 $s highway_zoo_te1_wu20k_n3s_t_risk2.0_100k_s$s")
done
failure_rates 80000 100000 failure_rates_100k_dsac_t.md "${FR[@]}"
# The DSAC-T risk-averse seeds 1 and 0 continued to 300k and 400k (twenty-fifth session), at 100k / 200k / 300k / 400k,
# beside the v1 risk-averse seeds 1 and 3 continued the same way, and the risk-neutral DSAC-T seeds 2 and 1 continued
# to 200k; failure rates over 200k-300k and 300k-400k (the windows of the v1 tables above), and over 100k-200k.
BR=()
for s in 1 0; do
  behaviour_rows "seed $s, DSAC-T, risk_coef 2" "100k=zoo_te1_wu20k_n3s_t_risk2.0_100k_s$s" \
    "200k=zoo_te1_wu20k_n3s_t_risk2.0_300k_200k_s$s" "300k=zoo_te1_wu20k_n3s_t_risk2.0_300k_s$s" \
    "400k, Table II rates=zoo_te1_wu20k_n3s_t_risk2.0_300k_ft_lr_s$s"
done
for s in 1 3; do
  behaviour_rows "seed $s, v1, risk_coef 2" "300k=zoo_te1_wu20k_n3s_risk2.0_300k_s$s" \
    "400k, Table II rates=zoo_te1_wu20k_n3s_risk2.0_300k_ft_lr_s$s"
done
for s in 2 1; do  # and the risk-neutral DSAC-T seeds 2 and 1 continued to 200k
  behaviour_rows "seed $s, DSAC-T" "100k=zoo_te1_wu20k_n3s_t_100k_s$s" "200k=zoo_te1_wu20k_n3s_t_200k_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_dsac_t_400k.md
study_failure_rates 200000 300000 failure_rates_n3s_300k_dsac_t.md zoo_te1_wu20k_n3s_t_risk2.0_300k "1 0"
study_failure_rates 300000 400000 failure_rates_n3s_400k_dsac_t.md zoo_te1_wu20k_n3s_t_risk2.0_300k_ft_lr "1 0"
study_failure_rates 100000 200000 failure_rates_n3s_200k_dsac_t.md zoo_te1_wu20k_n3s_t_200k "2 1"
# The critics with LayerNorm on the same schedule to 100k (twenty-sixth session), seeds 0-5, next to the v1 runs of the
# same seeds without it, and with the risk-averse actor (risk_coef 2: v1 seeds 0-5, LayerNorm seeds 0 and 1); failure
# rates over 80k-100k.
BR=()
for s in 0 1 2 3 4 5; do
  behaviour_rows "seed $s, 100k" "v1=zoo_te1_wu20k_n3s_100k_s$s" "v1, critic LayerNorm=zoo_te1_wu20k_n3s_ln_s$s" \
    "v1, risk_coef 2=zoo_te1_wu20k_n3s_risk2.0_100k_s$s" "v1, critic LayerNorm, risk_coef 2=zoo_te1_wu20k_n3s_ln_risk2.0_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_critic_ln.md
FR=()
for s in 0 1 2 3 4 5; do
  FR+=("zoo_te1_wu20k_n3s $s highway_zoo_te1_wu20k_n3s_100k_s$s" "zoo_te1_wu20k_n3s_ln $s highway_zoo_te1_wu20k_n3s_ln_s$s")
done
failure_rates 80000 100000 failure_rates_100k_critic_ln.md "${FR[@]}"
FR=()
for s in 0 1; do
  FR+=("zoo_te1_wu20k_n3s_risk2.0 $s highway_zoo_te1_wu20k_n3s_risk2.0_100k_s$s"
    "zoo_te1_wu20k_n3s_ln_risk2.0 $s highway_zoo_te1_wu20k_n3s_ln_risk2.0_s$s")
done
failure_rates 80000 100000 failure_rates_100k_critic_ln_risk2.0.md "${FR[@]}"
# Critic-guided action selection at deployment (twenty-seventh session; sb3-edsac evaluate --critic-candidates): the
# protocol of the bundled checkpoint and of the four steering-noise seeds at 400k (Table II rates over 300k-400k) with
# the actor alone (K = 1, rerun with the same code) and with the choices among K candidates; the LayerNorm 100k seeds
# with K = 16, risk 4 next to their own protocol runs; the bundled checkpoint on the checkpoint rule's seeds 100-299.
SEL=(k1_r0 k16_r0 k16_r2 k16_r4 k16_r8 k64_r2 k64_r0_s3_d15 k64_r2_s3_d15)
CR=()
for m in ck500k_s1 ft400k_s6 ft400k_s7 ft400k_s8 ft400k_s9; do
  for v in "${SEL[@]}"; do
    [ -d "$B/highway_critic_sel_${m}_$v" ] && CR+=(--protocol "$m, $v=$B/highway_critic_sel_${m}_$v")
  done
done
for sd in 100 200; do
  for v in k1_r0 k16_r4; do CR+=(--protocol "ck500k_s1, $v, seeds $sd-$((sd + 99))=$B/highway_critic_sel_ck500k_s1_${v}_seeds$sd"); done
done
for s in 0 1 2 3 4 5; do
  CR+=(--protocol "ln100k_s$s, k1_r0=$B/highway_zoo_te1_wu20k_n3s_ln_s$s")
  [ -d "$B/highway_critic_sel_ln100k_s${s}_k1_r0" ] && CR+=(--protocol "ln100k_s$s, k1_r0 (rerun)=$B/highway_critic_sel_ln100k_s${s}_k1_r0")
  CR+=(--protocol "ln100k_s$s, k16_r4=$B/highway_critic_sel_ln100k_s${s}_k16_r4")
done
$PY benchmarks/protocol_table.py "${CR[@]}" --out $B/critic_selection.md
# The bundled checkpoint with and without the selection on SUMO and under the test-road disturbances.
CS=()
for v in k1_r0 k16_r4; do
  CS+=(--protocol "ck500k_s1, $v (protocol on SUMO)=$B/sumo_critic_sel_ck500k_s1_$v"
    --disturbance "ck500k_s1, $v (protocol on SUMO)=$B/disturbance_test_road_critic_sel_ck500k_s1_$v")
done
$PY benchmarks/protocol_table.py "${CS[@]}" --out $B/critic_selection_sumo_disturbances.md
# Driver guidance without the Q-filter (twenty-eighth session): the steering-noise warm-up schedule with the
# behaviour-cloning term toward the IDM + MOBIL driver's labels (every labelled sample; lambda 2 on seeds 0-5, lambda
# 5 on seeds 0-2, lambda 0.5 on seed 0), next to the runs of the same seeds and schedule without it (the fifteenth to seventeenth
# sessions' and, seeds 0 and 1, this session's rerun) and the rule driver; failure rates over 80k-100k.
BR=(--protocol "IDM + MOBIL=$B/highway_headway:idm" --disturbance "IDM + MOBIL=$B/disturbance_test_road:idm")
# (twenty-ninth session) the label driver with MOBIL's braking bound 6 m/s^2 and no keep-right bias, its own row
[ -d "$B/highway_idm_bsafe6" ] && BR+=(--protocol "IDM + MOBIL, b_safe 6, no keep-right bias=$B/highway_idm_bsafe6"
  --disturbance "IDM + MOBIL, b_safe 6, no keep-right bias=$B/disturbance_test_road_idm_bsafe6")
# (thirty-eighth session) the faster label driver: MOBIL's braking bound 12 m/s^2, no keep-right bias, one lane of lookahead
[ -d "$B/highway_idm_la1_bsafe12" ] && BR+=(--protocol "IDM + MOBIL, b_safe 12, no keep-right bias, lookahead 1=$B/highway_idm_la1_bsafe12")
for s in 0 1 2 3 4 5; do
  behaviour_rows "seed $s, 100k" "v1=zoo_te1_wu20k_n3s_100k_s$s" "v1 (rerun, this session)=zoo_te1_wu20k_n3s_rerun28_100k_s$s" \
    "driver guidance, lambda 2=zoo_te1_wu20k_n3s_bc2.0_nofilter_100k_s$s" \
    "driver guidance, lambda 3=zoo_te1_wu20k_n3s_bc3.0_nofilter_100k_s$s" \
    "driver guidance, lambda 5=zoo_te1_wu20k_n3s_bc5.0_nofilter_100k_s$s" \
    "driver guidance, lambda 5 -> 1 over 20k-100k, label driver b_safe 6=zoo_te1_wu20k_n3s_bc5to1_nofilter_bsafe6_100k_s$s" \
    "driver guidance, lambda 5, label driver b_safe 6=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_100k_s$s" \
    "driver guidance, lambda 0.5=zoo_te1_wu20k_n3s_bc0.5_nofilter_100k_s$s"
  # (thirty-third session) the same recipe as the row above trained to 200k env steps from scratch
  behaviour_rows "seed $s, 200k" "driver guidance, lambda 5, label driver b_safe 6=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_s$s"
  # (thirty-sixth session) those 200k models resumed with lambda ramped to 0 over 200k-300k, then 100k more at lambda 0
  behaviour_rows "seed $s, 300k" "from the 200k model, lambda 5 -> 0 over 200k-300k=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_300k_s$s"
  behaviour_rows "seed $s, 400k" "then lambda 0 to 400k=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_400k_s$s"
  behaviour_rows "seed $s, 300k" "from the 200k model, lambda 5 -> 0 over 200k-300k, risk_coef 2=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_risk2.0_300k_s$s"
  behaviour_rows "seed $s, 300k" "from the 200k model, lambda 5 -> 1 over 200k-300k=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to1_300k_s$s"
  # (thirty-seventh session) the slower release (lambda 5 -> 0 over 200k-400k) at 300k and 400k; the release with Table II's rates
  behaviour_rows "seed $s, 300k" "lambda 5 -> 0 over 200k-400k, its 300k checkpoint (lambda 2.5)=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_over200k_400k_at300k_s$s"
  behaviour_rows "seed $s, 400k" "from the 200k model, lambda 5 -> 0 over 200k-400k=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_over200k_400k_s$s"
  behaviour_rows "seed $s, 300k" "from the 200k model, lambda 5 -> 0 over 200k-300k, Table II rates=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_lr_300k_s$s"
  # (thirty-eighth session) the 200k recipe with the faster label driver (b_safe 12, lookahead 1), its 100k checkpoint and final model
  behaviour_rows "seed $s, 100k" "driver guidance, lambda 5, label driver b_safe 12 + lookahead (its 100k checkpoint)=zoo_te1_wu20k_n3s_bc5.0_nofilter_la1bsafe12_200k_at100k_s$s"
  behaviour_rows "seed $s, 200k" "driver guidance, lambda 5, label driver b_safe 12 + lookahead=zoo_te1_wu20k_n3s_bc5.0_nofilter_la1bsafe12_200k_s$s"
  # (thirty-ninth session) lambda 2 with the faster label driver, 100k env steps
  behaviour_rows "seed $s, 100k" "driver guidance, lambda 2, label driver b_safe 12 + lookahead=zoo_te1_wu20k_n3s_bc2.0_nofilter_la1bsafe12_100k_s$s"
done
$PY benchmarks/protocol_table.py "${BR[@]}" --intervals --off-road --out $B/zoo_te1_driver_guidance.md
FR=()
for s in 0 1 2 3 4 5; do
  FR+=("zoo_te1_wu20k_n3s $s highway_zoo_te1_wu20k_n3s_100k_s$s"
    "zoo_te1_wu20k_n3s_rerun28 $s highway_zoo_te1_wu20k_n3s_rerun28_100k_s$s"
    "zoo_te1_wu20k_n3s_bc2.0_nofilter $s highway_zoo_te1_wu20k_n3s_bc2.0_nofilter_100k_s$s")
done
for s in 0 1 2; do FR+=("zoo_te1_wu20k_n3s_bc5.0_nofilter $s highway_zoo_te1_wu20k_n3s_bc5.0_nofilter_100k_s$s"); done
FR+=("zoo_te1_wu20k_n3s_bc0.5_nofilter 0 highway_zoo_te1_wu20k_n3s_bc0.5_nofilter_100k_s0")
for st in bc3.0_nofilter bc5.0_nofilter_bsafe6 bc5to1_nofilter_bsafe6 bc2.0_nofilter_la1bsafe12; do  # twenty-ninth, thirty-ninth session (failure_rates skips missing folders)
  for s in 0 1 2 3 4 5; do FR+=("zoo_te1_wu20k_n3s_$st $s highway_zoo_te1_wu20k_n3s_${st}_100k_s$s"); done
done
failure_rates 80000 100000 failure_rates_100k_driver_guidance.md "${FR[@]}"
study_failure_rates 180000 200000 failure_rates_200k_driver_guidance.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k "0 1 2 3 4 5"
study_failure_rates 280000 300000 failure_rates_300k_bc5to0.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_300k "0 1 2"
study_failure_rates 380000 400000 failure_rates_400k_bc5to0.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_400k "0 1"
study_failure_rates 280000 300000 failure_rates_300k_bc5to0_risk2.0.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_risk2.0_300k "0 1"
study_failure_rates 280000 300000 failure_rates_300k_bc5to1.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to1_300k "0 1"
study_failure_rates 380000 400000 failure_rates_400k_bc5to0_over200k_400k.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_over200k_400k "0 1"
study_failure_rates 280000 300000 failure_rates_300k_bc5to0_lr.md zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_lr_300k "0 1"
study_failure_rates 180000 200000 failure_rates_200k_la1bsafe12.md zoo_te1_wu20k_n3s_bc5.0_nofilter_la1bsafe12_200k "0 1"
# (thirty-eighth session) the safety shield: each policy's protocol without and with it (seeds 0-99; the 700k candidate
# also over seeds 100-299 and on SUMO)
SH=(--protocol "IDM + MOBIL=$B/highway_headway:idm")
for pair in "700k candidate (ft_lr_700k_s0)=ft_lr_700k_s0" "risk-averse 400k candidate (risk2_400k_s9)=zoo_te1_wu20k_n3s_300k_ft_lr_risk2.0_s9:risk2_400k_s9" \
  "bundled checkpoint=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_100k_s0:bundled_checkpoint" \
  "released to lambda 0, 400k, seed 0=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_400k_s0" \
  "released to lambda 0, 400k, seed 1=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_400k_s1"; do
  label=${pair%%=*} names=${pair#*=}
  plain=${names%%:*} shielded=${names#*:}
  [ -f "$B/highway_${shielded}_shield/episodes.csv" ] || continue
  SH+=(--protocol "$label=$B/highway_$plain" --protocol "$label, through the shield=$B/highway_${shielded}_shield")
done
[ -f "$B/highway_seeds100_ft_lr_700k_s0_shield/episodes.csv" ] && SH+=(--protocol "700k candidate, seeds 100-299=$B/highway_seeds100_ft_lr_700k_s0"
  --protocol "700k candidate, seeds 100-299, through the shield=$B/highway_seeds100_ft_lr_700k_s0_shield")
R0=zoo_te1_wu20k_n3s_bc5.0_nofilter_bsafe6_200k_bc5to0_400k_s0_shield
[ -f "$B/highway_seeds100_$R0/episodes.csv" ] && SH+=(--protocol "released to lambda 0, 400k, seed 0, seeds 100-299, through the shield=$B/highway_seeds100_$R0")
# (thirty-ninth session) the 700k candidate fine-tuned 50k env steps through the shield (ShieldedEnv)
# (penalties steer 100 / acc 10, and none) and, the control, 50k without it: each without the shield and through it
for pair in "fine-tuned 50k without the shield (control)=ft700k_plain_50k" \
  "fine-tuned 50k through the shield, penalties 100 / 10=ft700k_shield_p100_10_50k" \
  "fine-tuned 50k through the shield, no penalty=ft700k_shield_p0_50k"; do
  [ -f "$B/highway_${pair#*=}/episodes.csv" ] && SH+=(--protocol "700k candidate, ${pair%%=*}=$B/highway_${pair#*=}")
  [ -f "$B/highway_${pair#*=}_shield/episodes.csv" ] && SH+=(--protocol "700k candidate, ${pair%%=*}, through the shield=$B/highway_${pair#*=}_shield")
done
# (thirty-ninth session) the two fastest lambda-2 policies with the faster teacher (competent within 100k), through it
for s in 4 5; do
  n=zoo_te1_wu20k_n3s_bc2.0_nofilter_la1bsafe12_100k_s$s
  [ -f "$B/highway_${n}_shield/episodes.csv" ] && SH+=(--protocol "lambda 2, faster teacher, seed $s, 100k=$B/highway_$n"
    --protocol "lambda 2, faster teacher, seed $s, 100k, through the shield=$B/highway_${n}_shield")
  [ -f "$B/highway_seeds100_${n}_shield/episodes.csv" ] && SH+=(
    --protocol "lambda 2, faster teacher, seed $s, 100k, seeds 100-299, through the shield=$B/highway_seeds100_${n}_shield")
done
$PY benchmarks/protocol_table.py "${SH[@]}" --intervals --off-road --out $B/safety_shield.md
SHS=(--protocol "SUMO driver=$B/sumo_te1_200k:sumo" --protocol "700k candidate (ft_lr_700k_s0)=$B/sumo_ft_lr_700k_s0")
[ -f "$B/sumo_ft_lr_700k_s0_shield/episodes.csv" ] && SHS+=(--protocol "700k candidate, through the shield=$B/sumo_ft_lr_700k_s0_shield")
$PY benchmarks/protocol_table.py "${SHS[@]}" --intervals --off-road --out $B/safety_shield_sumo.md
