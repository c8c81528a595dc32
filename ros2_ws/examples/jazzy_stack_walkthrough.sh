#!/usr/bin/env bash
# Walk-through: the suppressor dropped into a Jazzy stack's velocity path, recorded, analysed.
#
#   producer (TwistStamped on cmd_vel_nav, where nav2's controller publishes on Jazzy)
#     -> suppressor (message_type twist_stamped, beta 0.3, in the velocity smoother's place)
#     -> cmd_vel -> base (a first-order velocity lag, publishing base/velocity)
#   recorder: cmd_vel_nav, cmd_vel, base/velocity; then `analyze --state/--command/--raw-command`
#
# Usage: ros2_ws/examples/jazzy_stack_walkthrough.sh [OUT_DIR] [COMMANDS]
# Writes OUT_DIR/bag, OUT_DIR/report/report.{json,md} and each process's log. Every process it
# starts is stopped on exit, by PID. Runs on either distro (PLANAR_QUAD_ROS_DISTRO); the message
# conventions are Jazzy's (TwistStamped cmd_vel).
set -euo pipefail
WS="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$WS/env.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# shellcheck source=lease_domain.sh
source "$WS/examples/lease_domain.sh"   # ROS_DOMAIN_ID, if not set: a safe domain, leased
OUT="${1:-runs/jazzy-walkthrough-$(date +%Y%m%d-%H%M%S)}"
COUNT="${2:-400}"
HERE="$WS/examples/jazzy_stack"
TWIST=geometry_msgs/msg/TwistStamped
mkdir -p "$OUT"
pids=()
cleanup() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; }
trap cleanup EXIT
echo "walk-through in ROS_DOMAIN_ID=$ROS_DOMAIN_ID, into $OUT"

python "$HERE/base.py" --rate 20 --lag 0.8 >"$OUT/base.log" 2>&1 &
pids+=($!)
ros2 run suppressor_node suppressor --ros-args \
    -p message_type:=twist_stamped -p beta:=0.3 -p step_period:=0.05 -p stamp_policy:=input \
    -p watchdog_timeout:=0.0 \
    -r quad/cmd_raw:=cmd_vel_nav -r quad/cmd:=cmd_vel -r quad/suppressor/status:=cmd_vel_suppressor/status \
    >"$OUT/suppressor.log" 2>&1 &
pids+=($!)
ros2 run analyzer_node recorder --ros-args -p "output:=$OUT/bag" \
    -p "topics:=[/cmd_vel_nav=$TWIST, /cmd_vel=$TWIST, /base/velocity=$TWIST]" \
    -p "expected_publishers:=[/cmd_vel=1, /base/velocity=1]" >"$OUT/recorder.log" 2>&1 &
rec=$!
pids+=("$rec")
# the recorder says when it has matched the suppressor's and the base's writers itself
for _ in $(seq 600); do
    grep -q "ready: all expected publishers matched" "$OUT/recorder.log" && break
    sleep 0.1
done
grep -q "ready: all expected publishers matched" "$OUT/recorder.log" \
    || { echo "the recorder never matched its publishers (log: $OUT/recorder.log)" >&2; exit 1; }
# the producer waits for its two readers (suppressor, recorder), sends COMMANDS, waits for acks
python "$HERE/producer.py" --rate 20 --count "$COUNT" --wait-subscribers 2 >"$OUT/producer.log" 2>&1
kill -INT "$rec"   # drains what it holds, writes metadata.yaml
wait "$rec"
ros2 run analyzer_node analyze "$OUT/bag" --out "$OUT/report" --episodes window:100 --bootstrap 200 \
    --state /base/velocity:twist.linear.x,twist.angular.z \
    --command /cmd_vel:twist.linear.x,twist.angular.z \
    --raw-command /cmd_vel_nav:twist.linear.x,twist.angular.z
