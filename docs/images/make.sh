#!/usr/bin/env bash
# Remakes docs/rendering.md's images with the engine's own commands: the reset state of each paper
# environment, and a GIF of the paper's DQN on Acrobot after 100,000 steps of training (its final
# model: the paper's "best" model, the one after the best training episode, can be much worse).
#   docs/images/make.sh [ENGINE]      (default: build/bin/engine)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
engine=${1:-$root/build/bin/engine}
images=$root/docs/images
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for env in cartpole acrobot lunarlander; do
  "$engine" render "$root/configs/dqn_$env.toml" --out "$images/$env.png"
done
"$engine" run "$root/configs/dqn_acrobot.toml" --set experiment.total_timesteps=100000 --out "$work"
"$engine" eval "$work/dqn_acrobot/seed_1693526400" --model final --episodes 1 --video "$images/dqn_acrobot.gif" --fps 15
