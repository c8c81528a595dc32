# Source me (bash): puts the project's venv, the built workspace and loopback-only DDS
# discovery into this shell, like a ROS setup.bash. Run ros2_ws/setup.sh once before, with the
# same PLANAR_QUAD_ROS_DISTRO (jazzy, the default, or kilted; a sourced real install wins).
# It says which ROS 2 is active (on stderr, in an interactive shell) and exports it as
# PLANAR_QUAD_ACTIVE_DISTRO ("jazzy wheels", "kilted wheels", "jazzy system", ...).
_pq_ws="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=distro.sh
source "$_pq_ws/distro.sh" || return 2 2>/dev/null || exit 2
if [[ ! -f "$PQ_INSTALL/setup.bash" ]]; then
    echo "env.sh: $PQ_INSTALL/setup.bash not found; run PLANAR_QUAD_ROS_DISTRO=$PQ_DISTRO $_pq_ws/setup.sh first" >&2
    return 1 2>/dev/null || exit 1
fi
_pq_venv="$PQ_VENV"
# venv activate and colcon's setup.bash read unset variables: allow it for callers with set -u.
case $- in *u*) _pq_nounset=1; set +u ;; *) _pq_nounset=0 ;; esac
# shellcheck disable=SC1091
source "$_pq_venv/bin/activate"
if [[ "$(cat "$_pq_ws/.mode-$PQ_DISTRO" 2>/dev/null)" == wheels ]]; then
    case ":${AMENT_PREFIX_PATH:-}:" in
        *":$_pq_venv:"*) ;;
        *) export AMENT_PREFIX_PATH="$_pq_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
    esac
fi
# shellcheck disable=SC1091
source "$PQ_INSTALL/setup.bash"
export PLANAR_QUAD_ACTIVE_DISTRO="$PQ_DISTRO $PQ_MODE"
if [[ $- == *i* ]]; then
    echo "env.sh: ROS 2 $PQ_DISTRO ($PQ_MODE), workspace $PQ_INSTALL" >&2
fi
# DDS discovery stays on loopback (mandatory on these machines; see README).
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY
# Without a real ROS 2 CLI, this workspace's stand-in `ros2 run` (same lookup) goes first on
# PATH, also ahead of another checkout's stand-in sourced earlier in this shell.
_pq_ros2="$(command -v ros2 2>/dev/null || true)"
if [[ "$_pq_ros2" != "$_pq_ws/bin/ros2" ]] && { [[ -z "$_pq_ros2" ]] || grep -q "Stand-in for the ros2 CLI" "$_pq_ros2" 2>/dev/null; }; then
    export PATH="$_pq_ws/bin:$PATH"
fi
unset _pq_ros2
[[ $_pq_nounset == 1 ]] && set -u
unset _pq_ws _pq_venv _pq_nounset PQ_MODE PQ_DISTRO PQ_VENV PQ_BUILD PQ_INSTALL
