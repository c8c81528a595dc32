#!/usr/bin/env bash
# Example: start the recorder node alone with `ros2 run` and its YAML parameters; extra
# arguments are appended after --ros-args (e.g. -p name:=value, -r from:=to).
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec ros2 run analyzer_node recorder --ros-args --params-file "$WS/params/recorder.yaml" "$@"
