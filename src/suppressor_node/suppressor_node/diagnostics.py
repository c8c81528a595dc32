"""What the suppressor reports on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): its
effective parameters, refusal counts, watchdog state and the chain's limit hits. No rclpy: the
node turns these pairs into KeyValues."""

from __future__ import annotations

import json
from typing import Any

#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN = 0, 1


def watchdog_state(timeout: float, active: bool, due: bool) -> str:
    """``off`` (timeout 0), ``active`` (sending timeout commands), ``watching`` (a raw command
    is due) or ``resting`` (none is: between episodes)."""
    if timeout <= 0:
        return "off"
    return "active" if active else ("watching" if due else "resting")


def report(
    params: dict[str, Any],
    chain: list[dict[str, Any]],
    hits: dict[str, int],
    counts: tuple[int, int, int],
    watchdog: str,
) -> tuple[int, str, list[tuple[str, str]]]:
    """``(level, message, key-value pairs)`` of one DiagnosticStatus; ``counts`` are the refused
    raw commands in all, those since the last report, and the duplicates."""
    rejected, new, duplicates = counts
    values = [
        (k, json.dumps(params[k]) if isinstance(params[k], list | tuple) else str(params[k]))
        for k in (
            "message_type",
            "mode",
            "beta",
            "noise_kind",
            "noise_std",
            "noise_correlation",
            "seed",
            "enabled",
            "watchdog_timeout",
            "timeout_action",
            "safe_command",
            "step_period",
        )
        if k in params
    ]
    values += [
        ("filter_chain (effective)", json.dumps(chain)),
        ("rejected", str(rejected)),
        ("duplicates", str(duplicates)),
        ("watchdog", watchdog),
    ]
    values += [(f"hits: {label}", str(n)) for label, n in hits.items()]
    if watchdog == "active":
        return (
            WARN,
            f"no raw command for over {params.get('watchdog_timeout')} s: {params.get('timeout_action')}",
            values,
        )
    if new:
        return WARN, f"{new} raw command(s) refused since the last report ({rejected} in all)", values
    return OK, "ok", values
