#!/usr/bin/env bash
# Run v55 of docs/RESULTS.md: a walk in at most 30 minutes of training on two cores, in two
# stages (1-base: from scratch, 4.25M samples; 2-pushes: 1M samples of large fore-aft pushes),
# then the selection of stage 2's checkpoints in the speed loop (not counted as training):
#   examples/walk-30/run.sh [OUT]   (default OUT: runs/walk-30/selected-wc.zip)
# A finished stage is kept, an interrupted one resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-runs/walk-30/selected-wc.zip}"
for step in 1-base 2-pushes; do
  run="runs/walk-30/$step"
  if [ -f "$run/policy.zip" ]; then echo "$run: done"; continue; fi
  if [ -f "$run/config.json" ]; then lorm train --out "$run" --resume
  else lorm train --config "examples/walk-30/$step.toml" --out "$run"; fi
done
lorm export runs/walk-30/2-pushes --best walk-conditions --speed-loop-set ki_y=0.3 --out "$out"
