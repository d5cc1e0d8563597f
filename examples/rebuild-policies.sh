#!/usr/bin/env bash
# Rebuild every shipped policy from its config: train, then export the checkpoint that the policy's
# selection rule picks on the selection seeds 100-102 (lorm.export); report them on other seeds.
#   examples/rebuild-policies.sh [NAME ...]      (default: all six; about 2 h 45 min on 2 cores)
# walk is a chain of fine-tunings (docs/guide/walk.md), each from the export before it:
#   examples/walk-base.toml   stage 1, from scratch             -> runs/walk-base/selected-wc.zip
#   examples/walk.toml        stage 2                           -> runs/walk/selected-wc.zip
#   examples/push-walk/       stage 3: seven steps of growing pushes -> runs/push-walk/selected-wc.zip
#   examples/push-walk-side-steps.toml  stage 4: the side steps, exported with its speed loop
# Runs go to runs/NAME (an existing run is continued with --resume, never overwritten).
set -euo pipefail
cd "$(dirname "$0")/.."
declare -A RULE=(
  [fast-plain]=speed [track-0.156]=tracking [track-0.313]=tracking
  [track-push]=tracking [track-slopes]=tracking [walk]=walk-conditions
)
declare -A CONFIG=(  # the config that trains the shipped file (default: examples/NAME.toml)
  [walk]=examples/push-walk-side-steps.toml
)
declare -A LOOP=(  # the speed loop the shipped file runs its network in (lorm.speed_loop)
  [walk]="ki_y=0.3"
)
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(fast-plain track-0.156 track-0.313 track-push track-slopes walk)
for name in "${names[@]}"; do
  rule=${RULE[$name]:-}
  if [ -z "$rule" ]; then
    echo "rebuild-policies.sh: unknown policy '$name'; valid: ${!RULE[*]}" >&2
    exit 2
  fi
done
train() {  # train() CONFIG RUN: start the run, or continue it
  if [ -f "$2/config.json" ]; then
    lorm train --out "$2" --resume
  else
    lorm train --config "$1" --out "$2"
  fi
}
for name in "${names[@]}"; do
  config=${CONFIG[$name]:-examples/$name.toml}
  run="runs/$(basename "$config" .toml)"
  if [ "$name" = walk ]; then  # the chain before the last fine-tuning (each step's init_from)
    train examples/walk-base.toml runs/walk-base
    lorm export runs/walk-base --out runs/walk-base/selected-wc.zip  # its last checkpoint
    train examples/walk.toml runs/walk
    lorm export runs/walk --best walk-conditions --out runs/walk/selected-wc.zip
    examples/push-walk/run.sh  # runs/push-walk/1-back6 ... 7-fore-aft
    lorm export runs/push-walk/7-fore-aft --best walk-conditions --out runs/push-walk/selected-wc.zip
  fi
  loop=()
  [ -n "${LOOP[$name]:-}" ] && read -ra loop <<< "--speed-loop-set ${LOOP[$name]}"
  train "$config" "$run"
  lorm export "$run" --best "${RULE[$name]}" "${loop[@]}" --out "src/lorm/data/policies/$name.zip"
done
