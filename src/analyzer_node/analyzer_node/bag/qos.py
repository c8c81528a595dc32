"""Publisher QoS profiles as rosbag2 records them (``offered_qos_profiles``), so ``ros2 bag
play`` restores them. No rclpy: a profile is read by its attributes (rclpy's QoSProfile has them)."""

from __future__ import annotations

from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

#: rmw's infinite duration, as rosbag2 writes it.
INFINITE = QosTime(2147483647, 4294967295)


def _time(d: Any) -> QosTime:
    ns = int(getattr(d, "nanoseconds", d))
    if ns >= 2**63 - 1 or ns < 0 or ns // 10**9 > 2147483647:
        return INFINITE
    return QosTime(ns // 10**9, ns % 10**9)


def _enum(kind: type, v: Any) -> Any:
    try:
        return kind(int(getattr(v, "value", v)))
    except (ValueError, TypeError):
        return kind(0)


def offered(profile: Any) -> Qos:
    """One publisher's QoS (an rclpy QoSProfile, or anything with its attributes)."""
    return Qos(
        _enum(QosHistory, profile.history),
        int(profile.depth),
        _enum(QosReliability, profile.reliability),
        _enum(QosDurability, profile.durability),
        _time(profile.deadline),
        _time(profile.lifespan),
        _enum(QosLiveliness, profile.liveliness),
        _time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )
