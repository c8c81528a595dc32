#!/usr/bin/env bash
# Example: insert the suppressor between two topics of another stack, e.g. a teleop or
# policy publishing geometry_msgs/Twist on /teleop/cmd_vel and a base listening on /cmd_vel:
#   IN=/teleop/cmd_vel OUT=/cmd_vel TYPE=twist BETA=0.5 ros2_ws/examples/suppressor_drop_in.sh
# TYPE is twist, float64_multi_array (set DIM) or rotor_command. Extra arguments are passed
# after --ros-args (e.g. -p noise_kind:=white -p noise_std:=0.05).
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
IN="${IN:-/teleop/cmd_vel}"
OUT="${OUT:-/cmd_vel}"
TYPE="${TYPE:-twist}"
case "$TYPE" in twist) DIM=6 ;; rotor_command) DIM=2 ;; *) DIM="${DIM:?set DIM for float64_multi_array}" ;; esac
exec ros2 run suppressor_node suppressor --ros-args \
    --params-file "$WS/params/suppressor.yaml" \
    -p "message_type:=$TYPE" -p "action_dim:=$DIM" -p "beta:=${BETA:-0.85}" \
    -r "quad/cmd_raw:=$IN" -r "quad/cmd:=$OUT" -r "quad/suppressor/status:=${OUT}_suppressor/status" \
    "$@"
