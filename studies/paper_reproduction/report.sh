#!/usr/bin/env bash
# Figures and tables of the study from the committed run folders (no training, about a minute):
# each comparison of runs.json at its budget, final return = mean of the last 5 evaluations.
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PY:-.venv/bin/python}
$PY -m sb3_edsac plot --study studies/paper_reproduction/runs.json -o studies/paper_reproduction/figures --format png \
  --last-k 5 --ylim -60000 30000
