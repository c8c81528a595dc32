"""Reasons from a policy's errors, without torch (the node imports it for any policy)."""

from __future__ import annotations


def error_reason(exc: Exception) -> str:
    """What went wrong: the last non-empty line of the message (a TorchScript error starts with
    the generic "The following operation failed in the TorchScript interpreter" and ends with
    the reason)."""
    return next((line.strip() for line in reversed(str(exc).splitlines()) if line.strip()), repr(exc))


def finite_at_zero(where: str, out: object) -> str | None:
    """The one load check of every policy path (a file behind a spec, a bare TorchScript actor,
    a command-memory actor): why its answer for the zero state is refused, or None."""
    import numpy as np

    values = np.asarray(out, dtype=float).reshape(-1)
    if np.all(np.isfinite(values)):
        return None
    return f"{where} gives a non-finite command {values.tolist()} for the zero state; expected finite numbers"
