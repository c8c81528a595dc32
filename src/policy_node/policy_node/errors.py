"""Reasons from a policy's errors, without torch (the node imports it for any policy)."""

from __future__ import annotations


def error_reason(exc: Exception) -> str:
    """What went wrong: the last non-empty line of the message (a TorchScript error starts with
    the generic "The following operation failed in the TorchScript interpreter" and ends with
    the reason)."""
    return next((line.strip() for line in reversed(str(exc).splitlines()) if line.strip()), repr(exc))
