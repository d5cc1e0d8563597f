#!/usr/bin/env bash
# The push probe of docs/RESULTS.md ("A probe after v49"): seven fine-tunings of the shipped walk,
# each from the one before, at one speed (0.3 m/s), on ever larger pushes; about 35 min on 2
# cores. Each step's falls under the paper's pushes at the selection seeds, and under fixed ones:
#   examples/push-probe/run.sh [STEP ...]     (default: all seven, in order; a finished step is kept)
#   python bench/push_falls.py --policy runs/push-probe/STEP --seeds 100 101 102 103 104 105 106 107 108 109
#   python bench/push_falls.py --policy runs/push-probe/STEP --seeds 0 --fixed -10 -8 8 10
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(1-back6 2-back8 3-back10 4-back10 5-fore-aft 6-fore-aft 7-fore-aft)
for step in "${steps[@]}"; do
  if [ ! -f "examples/push-probe/$step.toml" ]; then
    echo "run.sh: unknown step '$step'; valid: $(cd examples/push-probe && ls *.toml | sed 's/.toml//' | tr '\n' ' ')" >&2
    exit 2
  fi
done
for step in "${steps[@]}"; do
  out="runs/push-probe/$step"
  if [ -f "$out/policy.zip" ]; then echo "$out: done"; continue; fi
  if [ -f "$out/config.json" ]; then lorm train --out "$out" --resume
  else lorm train --config "examples/push-probe/$step.toml" --out "$out"; fi
done
