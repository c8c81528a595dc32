# Sourced by the examples: when ROS_DOMAIN_ID is not set, lease one the way every run of the
# project does (planar_quad_eval.graph.launcher.domain_lease): a safe domain (1-101, 215-232, whose
# RTPS ports stay below Linux's ephemeral range) that no other run on this machine holds, by
# flock on its lock file. File descriptor 8 holds the lease until the sourcing script exits.
if [[ -z "${ROS_DOMAIN_ID:-}" ]]; then
    read -r _pq_locks _pq_domains < <(python -c \
        'from planar_quad_eval.graph.launcher import shell_lease_candidates as c; print(c())')
    for _pq_d in $_pq_domains; do
        exec 8>"$_pq_locks/$_pq_d.lock"
        if flock -n 8; then
            export ROS_DOMAIN_ID=$_pq_d
            break
        fi
        exec 8>&-
    done
    unset _pq_locks _pq_domains _pq_d
    if [[ -z "${ROS_DOMAIN_ID:-}" ]]; then
        echo "no free ROS_DOMAIN_ID: every safe domain (1-101, 215-232) is held by another run" >&2
        exit 1
    fi
fi
