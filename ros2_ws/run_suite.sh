#!/usr/bin/env bash
# The project's main job: set up (idempotent), then run the evaluation suite through the
# node graph. Arguments go to `ros2 run planar_quad_eval run_suite` (see --help).
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
for arg in "$@"; do
    if [[ "$arg" == -h || "$arg" == --help ]]; then  # the options, without running the set-up
        # shellcheck disable=SC1091
        if source "$WS/env.sh" 2>/dev/null; then exec ros2 run planar_quad_eval run_suite --help; fi
        echo "run_suite.sh [--quick] [--out DIR] [--only ci1 ci2 ci3 sweep h2h] [--jobs N] [--backend local|ray]"
        echo "  (every option and its default: run ./ros2_ws/setup.sh once, then run_suite.sh --help again)"
        exit 0
    fi
done
"$WS/setup.sh"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cd "$(dirname "$WS")"
exec ros2 run planar_quad_eval run_suite "$@"
