#!/usr/bin/env bash
# Rebuild every shipped policy from its config: train, then export the checkpoint that the policy's
# selection rule picks on the selection seeds 100-102 (lorm.export); report them on other seeds.
#   examples/rebuild-policies.sh [NAME ...]      (default: all six; about 2 h on 2 cores)
# walk has two stages: examples/walk-base.toml, exported to runs/walk-base/selected-wc.zip, then
# examples/walk.toml, which starts from that file.
# Runs go to runs/NAME (an existing run is continued with --resume, never overwritten).
set -euo pipefail
cd "$(dirname "$0")/.."
declare -A RULE=(
  [fast-plain]=speed [track-0.156]=tracking [track-0.313]=tracking
  [track-push]=tracking [track-slopes]=tracking [walk]=walk-conditions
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
  if [ "$name" = walk ]; then  # stage 1, whose export examples/walk.toml fine-tunes (init_from)
    train examples/walk-base.toml runs/walk-base
    lorm export runs/walk-base --out runs/walk-base/selected-wc.zip  # its last: v12's pick
  fi
  train "examples/$name.toml" "runs/$name"
  lorm export "runs/$name" --best "${RULE[$name]}" --out "src/lorm/data/policies/$name.zip"
done
