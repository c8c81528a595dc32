#!/usr/bin/env bash
# The project's test command: set up (idempotent), then pytest over tests/.
# Extra arguments go to pytest, e.g. ./ros2_ws/test.sh -k lockstep -x
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$WS/setup.sh"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$(dirname "$WS")"
exec python -m pytest "$@"
