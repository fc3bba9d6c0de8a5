"""The independent check's bad-input error (no units)."""

from __future__ import annotations


class IndependentInputError(ValueError):
    """A plan folder the independent check cannot read: one line naming the file and field."""
