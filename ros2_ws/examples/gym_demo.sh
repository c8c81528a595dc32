#!/usr/bin/env bash
# Example: a Gymnasium env as the plant: gym_sim, a policy for it, the suppressor in front of the
# env and the recorder, four `ros2 run` processes in lockstep, then the bag's metrics. Usage:
#   ros2_ws/examples/gym_demo.sh POLICY_ZIP [ENV_ID] [BAG_DIR] [EPISODES] [BETA]
# e.g. ros2_ws/examples/gym_demo.sh src/policy_node/policies/field/Hopper-v5/ppo_s0/policy.zip Hopper-v5
# Every process it starts is stopped on exit, by PID.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# shellcheck source=lease_domain.sh
source "$WS/examples/lease_domain.sh"   # ROS_DOMAIN_ID, if not set: a safe domain, leased
POLICY="${1:?usage: gym_demo.sh POLICY_ZIP [ENV_ID] [BAG_DIR] [EPISODES] [BETA]}"
ENV_ID="${2:-Hopper-v5}"
BAG="${3:-runs/gym-demo-$(date +%Y%m%d-%H%M%S)}"
EPISODES="${4:-3}"
BETA="${5:-0.85}"
ACT_DIM="$(python -c "from gym_sim.envs import describe, make_plant_env; print(describe(make_plant_env('$ENV_ID'), '$ENV_ID').act_dim)")"
echo "gym demo: $ENV_ID, beta $BETA, in ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

ros2 run analyzer_node recorder --ros-args --params-file "$WS/params/recorder.yaml" -p "output:=$BAG" \
    -p "topics:=[/gym/obs, /gym/cmd_raw, /gym/cmd, /gym/episode]" \
    -p "expected_publishers:=[/gym/obs=1, /gym/cmd_raw=1, /gym/cmd=1, /gym/episode=1]" &
pids+=($!)
ros2 run policy_node policy --ros-args -p "env_id:=$ENV_ID" -p policy:=sb3 -p "policy_file:=$POLICY" &
pids+=($!)
ros2 run suppressor_node suppressor --ros-args -p message_type:=action_command -p "action_dim:=$ACT_DIM" \
    -p "beta:=$BETA" &
pids+=($!)
ros2 run gym_sim sim --ros-args -p "env_id:=$ENV_ID" -p "n_episodes:=$EPISODES" -p wait_for_subscribers:=2 \
    -p "wait_for_ready:=[recorder/ready]" -p "beta:=$BETA" -p suppressor_mode:=command &
sim=$!
pids+=("$sim")
wait "$sim"
wait "${pids[0]}"   # the recorder stops by itself at the run's end
echo "bag written: $BAG (domain $ROS_DOMAIN_ID)"
python - "$BAG" "$ENV_ID" <<'PY'
import sys
from analyzer_node.gym_bags import read_gym_bag
from analyzer_node.gym_metrics import episode_metrics
from gym_sim.envs import describe, make_plant_env
spec = describe(make_plant_env(sys.argv[2]), sys.argv[2])
for e in read_gym_bag(sys.argv[1])[0]:
    m = episode_metrics(e.rewards, e.u_app, spec.action_low, spec.action_high)
    print(f"episode {e.episode}: {e.reason}, return {m['return']:.1f}, Sm {m['smoothness']:.3f}, steps {int(m['length'])}")
PY
