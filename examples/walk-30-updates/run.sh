#!/usr/bin/env bash
# Run v59 of docs/RESULTS.md: examples/walk-30/'s two stages with run v58's update (minibatches
# of 256, 7 epochs) in both, then the selection of stage 2's checkpoints in the speed loop (not
# counted as training):
#   examples/walk-30-updates/run.sh [OUT]   (default OUT: runs/walk-30-updates/selected-wc.zip)
# Runs go to runs/walk-30-updates/STAGE; a finished stage is kept, an interrupted one resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-runs/walk-30-updates/selected-wc.zip}"
for step in 1-base 2-pushes; do
  run="runs/walk-30-updates/$step"
  if [ -f "$run/policy.zip" ]; then echo "$run: done"; continue; fi
  if [ -f "$run/config.json" ]; then lorm train --out "$run" --resume
  else lorm train --config "examples/walk-30-updates/$step.toml" --out "$run"; fi
done
lorm export runs/walk-30-updates/2-pushes --best walk-conditions --speed-loop-set ki_y=0.3 --out "$out"
