"""The one error of bag I/O: what cannot be written or read, and why."""

from __future__ import annotations


class BagError(ValueError):
    """A bag cannot be written or read; the message says which and why."""
