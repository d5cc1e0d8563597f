#!/usr/bin/env bash
# Stage 3 of the shipped walk (examples/rebuild-policies.sh walk): seven fine-tunings of stage 2's
# export, each from the one before, on ever larger pushes (6-10 N backward, then 6-10 N fore-aft),
# the walk's commands drawn as in training (about 36 min on 2 cores):
#   examples/push-walk/run.sh [STEP ...]   (default: all seven, in order; a finished step is kept)
# The configs are this folder's; the runs go to runs/push-walk/STEP. Each step's falls under the
# paper's pushes at the selection seeds, and under fixed ones:
#   python bench/push_falls.py --policy runs/push-walk/STEP --seeds 100 101 102 103 104 105 106 107 108 109
#   python bench/push_falls.py --policy runs/push-walk/STEP --seeds 0 --fixed -10 -8 8 10
set -euo pipefail
folder="$(basename "$(dirname "$0")")"  # push-walk
cd "$(dirname "$0")/../.."
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(1-back6 2-back8 3-back10 4-back10 5-fore-aft 6-fore-aft 7-fore-aft)
for step in "${steps[@]}"; do
  if [ ! -f "examples/$folder/$step.toml" ]; then
    echo "run.sh: unknown step '$step'; valid: $(cd "examples/$folder" && ls *.toml | sed 's/.toml//' | tr '\n' ' ')" >&2
    exit 2
  fi
done
for step in "${steps[@]}"; do
  out="runs/$folder/$step"
  if [ -f "$out/policy.zip" ]; then echo "$out: done"; continue; fi
  if [ -f "$out/config.json" ]; then lorm train --out "$out" --resume
  else lorm train --config "examples/$folder/$step.toml" --out "$out"; fi
done
