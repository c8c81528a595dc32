#!/usr/bin/env bash
# Example: the simulator, the LQR policy and the recorder as three `ros2 run` processes in
# lockstep, parameters from the YAML files in ros2_ws/params. Usage:
#   ros2_ws/examples/lockstep_demo.sh [BAG_DIR] [EPISODES]
# Every process it starts is stopped on exit, by PID.
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# shellcheck source=lease_domain.sh
source "$WS/examples/lease_domain.sh"   # ROS_DOMAIN_ID, if not set: a safe domain, leased
echo "lockstep demo in ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
BAG="${1:-runs/demo-$(date +%Y%m%d-%H%M%S)}"
EPISODES="${2:-4}"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT

# The recorder says on recorder/ready when it has matched these publishers itself; the
# simulator waits for that (and for its handshake through the policy) before episode 0.
ros2 run analyzer_node recorder --ros-args --params-file "$WS/params/recorder.yaml" -p "output:=$BAG" \
    -p "topics:=[/quad/state, /quad/cmd, /quad/episode, /clock]" \
    -p "expected_publishers:=[/quad/state=1, /quad/cmd=1, /quad/episode=1]" &
pids+=($!)
# The policy publishes quad/cmd_raw; without a suppressor it is remapped straight to quad/cmd.
ros2 run policy_node policy --ros-args --params-file "$WS/params/policy.yaml" -r quad/cmd_raw:=quad/cmd &
pids+=($!)
ros2 run quad_sim sim --ros-args --params-file "$WS/params/quad_sim.yaml" \
    -p "n_episodes:=$EPISODES" -p wait_for_subscribers:=2 -p "wait_for_ready:=[recorder/ready]" &
sim=$!
pids+=("$sim")
wait "$sim"
wait "${pids[0]}"   # the recorder stops by itself at the run's end
echo "bag written: $BAG (domain $ROS_DOMAIN_ID)"
