"""The analysis layer's error type."""

from __future__ import annotations

__all__ = ["AnalysisError"]


class AnalysisError(ValueError):
    """A trajectory cannot be analysed as asked (no parameters in its metadata, mismatched runs, bad options)."""
