#!/usr/bin/env bash
# Seven fine-tunings of the shipped walk, each from the one before, on ever larger pushes:
#   examples/push-probe/run.sh [STEP ...]  the probe of docs/RESULTS.md ("A probe after v49"), the
#                                          command held at 0.3 m/s (about 35 min on 2 cores)
#   examples/push-walk/run.sh [STEP ...]   run v50: the same steps with the walk's commands drawn
#   examples/push-walk-earned/run.sh [STEP ...]
#                                          run v53: v50's steps, the recovery window paying only
#                                          imitation in full
# (default: all seven, in order; a finished step is kept). The configs are this folder's; the runs
# go to runs/FOLDER/STEP. Each step's falls under the paper's pushes at the selection seeds, and
# under fixed ones:
#   python bench/push_falls.py --policy runs/FOLDER/STEP --seeds 100 101 102 103 104 105 106 107 108 109
#   python bench/push_falls.py --policy runs/FOLDER/STEP --seeds 0 --fixed -10 -8 8 10
set -euo pipefail
folder="$(basename "$(dirname "$0")")"  # push-probe, or push-walk(-earned) (links to this script)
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
