# Sourced by setup.sh and env.sh (bash): which ROS 2 this workspace uses, and where that
# distro's venv and build live, so switching distros never mixes them.
#   PLANAR_QUAD_ROS_DISTRO=jazzy (the default: the LTS, until 2029-05) or kilted (EOL 2026-12-31)
#   chooses the PyPI wheels; a real ROS 2 install that is sourced (ROS_DISTRO set and a real
#   `ros2` on PATH) wins over it: its distro, its rclpy (docs/operations.md).
# Sets PQ_MODE (wheels|system), PQ_DISTRO, PQ_VENV (PLANAR_QUAD_VENV or ros2_ws/.venv-DISTRO),
# PQ_BUILD, PQ_INSTALL (ros2_ws/build-DISTRO, ros2_ws/install-DISTRO).
_pq_here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
_pq_cli="$(command -v ros2 2>/dev/null || true)"
if [[ -n "${ROS_DISTRO:-}" && -n "$_pq_cli" ]] && ! grep -q "Stand-in for the ros2 CLI" "$_pq_cli" 2>/dev/null; then
    PQ_MODE=system
    PQ_DISTRO="$ROS_DISTRO"
    if [[ -n "${PLANAR_QUAD_ROS_DISTRO:-}" && "$PLANAR_QUAD_ROS_DISTRO" != "$ROS_DISTRO" ]]; then
        echo "note: the sourced ROS 2 $ROS_DISTRO install wins over PLANAR_QUAD_ROS_DISTRO=$PLANAR_QUAD_ROS_DISTRO" >&2
    fi
else
    PQ_MODE=wheels
    PQ_DISTRO="${PLANAR_QUAD_ROS_DISTRO:-jazzy}"
    # a distro's name only: a path such as jazzy/ or ../distros/jazzy would name other folders
    if [[ ! "$PQ_DISTRO" =~ ^[a-z]+$ || ! -f "$_pq_here/distros/$PQ_DISTRO/requirements-ros-wheels.txt" ]]; then
        echo "PLANAR_QUAD_ROS_DISTRO=$PQ_DISTRO refused: expected jazzy (the default, the LTS) or kilted" >&2
        unset _pq_here _pq_cli
        return 2
    fi
fi
PQ_VENV="${PLANAR_QUAD_VENV:-$_pq_here/.venv-$PQ_DISTRO}"
PQ_BUILD="$_pq_here/build-$PQ_DISTRO"
PQ_INSTALL="$_pq_here/install-$PQ_DISTRO"
unset _pq_here _pq_cli
