#!/usr/bin/env bash
# Retrain a shipped policy (PPO, stable-baselines3) into DIR, then evaluate it:
#   ./ros2_ws/train_policy.sh [DIR] [TIMESTEPS] [SEED] [SCENARIO]
# Defaults reproduce the shipped file src/policy_node/policies/nominal_hover_ppo/policy.pt
# bit for bit on these machines (600000 steps, seed 0, about 65-90 s on 2 cores); SCENARIO
# heavy_payload or agile_pitch reproduces the matched policies shipped beside it.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$WS/setup.sh"
# shellcheck disable=SC1091
source "$WS/env.sh"
OUT="${1:-runs/train-$(date +%Y%m%d-%H%M%S)}"
ros2 run policy_training train --out "$OUT" --timesteps "${2:-600000}" --seed "${3:-0}" --scenario "${4:-nominal_hover}"
ros2 run policy_training evaluate --policy torchscript --policy-file "$OUT/policy.pt" --out "$OUT"
