#!/usr/bin/env bash
# Runs v55-v73 of docs/RESULTS.md: a walk in at most 30 minutes of training on two cores, in two
# stages (1-base: from scratch, 4.25M samples; then one stage 2, 1M samples but v60's 2M), then the
# selection of stage 2's checkpoints in the speed loop (not counted as training):
#   examples/walk-30/run.sh [STAGE2 [OUT]]
#     STAGE2  2-pushes (run v55, the default), 2-side-steps (v56), 2-wide-side-steps (v57) or
#             2-pushes-more-updates (v58) or 2-pushes-2m (v60: v58 for 2M samples)
#   examples/walk-30-updates/run.sh [2-pushes [OUT]]
#             run v59: that folder's two stages (a link to this script)
#   examples/walk-30-push-ramp/run.sh [2-pushes|2-pushes-stops [OUT]]
#             run v61: stage 1 with the pushes at full size from 2.5M samples, then v58's stage 2;
#             2-pushes-stops: run v62, v61's stage 2 with three times the zero commands
#   examples/walk-30-push-ramp-early/run.sh [2-pushes [OUT]]
#             run v63: v61 with the pushes at full size from 1.5M samples; 2-pushes-12n:
#             run v64, its stage 2 with pushes up to 12 N; 2-pushes-often: v65, one every 100 steps;
#             2-pushes-seed1, -seed2, -seed3: run v69, its stage 2 with training seeds 1-3;
#             2-pushes-sideways: run v70, its stage 2 with a quarter of the pushes sideways
#   examples/walk-30-recovery/run.sh [2-pushes [OUT]]
#             run v66: v63 with stage 2's recovery windows in stage 1 too
#   examples/walk-30-push-ramp-earlier/run.sh [2-pushes [OUT]]
#             run v67: v63 with the pushes at full size from 0.5M samples
#   examples/walk-30-push-ramp-earlier-seed1/run.sh [2-pushes [OUT]]
#             run v71: v67 with training seed 1 in both stages
#   examples/walk-30-push-ramp-early-seed1/run.sh [2-pushes [OUT]]
#             run v73: v63 with training seed 1 in both stages
#   examples/walk-30-push-often/run.sh [2-pushes [OUT]]
#             run v68: v63 with a push every 100 steps in stage 1
#     OUT     default runs/FOLDER/selected-STAGE2.zip
# The configs are the folder's; runs go to runs/FOLDER/STAGE; a finished stage is kept, an
# interrupted one resumed.
set -euo pipefail
folder="$(basename "$(dirname "$0")")"  # walk-30, or a folder whose run.sh links to this one
cd "$(dirname "$0")/../.."
stage2="${1:-2-pushes}"
case "$stage2" in
  1-base|*[!a-z0-9-]*|"") stage2="";;
esac
if [ -z "$stage2" ] || [ ! -f "examples/$folder/$stage2.toml" ]; then
  echo "run.sh: unknown STAGE2 '${1:-}'; valid: $(cd "examples/$folder" && ls 2-*.toml | sed 's/.toml//' | tr '\n' ' ')" >&2
  exit 2
fi
out="${2:-runs/$folder/selected-$stage2.zip}"
for step in 1-base "$stage2"; do
  run="runs/$folder/$step"
  if [ -f "$run/policy.zip" ]; then echo "$run: done"; continue; fi
  if [ -f "$run/config.json" ]; then lorm train --out "$run" --resume
  else lorm train --config "examples/$folder/$step.toml" --out "$run"; fi
done
lorm export "runs/$folder/$stage2" --best walk-conditions --speed-loop-set ki_y=0.3 --out "$out"
