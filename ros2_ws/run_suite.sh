#!/usr/bin/env bash
# The project's main job: set up (idempotent), then run the evaluation suite through the
# node graph. Arguments go to `ros2 run planar_quad_eval run_suite` (see --help).
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$WS/setup.sh"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$(dirname "$WS")"
exec ros2 run planar_quad_eval run_suite "$@"
