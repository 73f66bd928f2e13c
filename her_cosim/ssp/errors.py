"""The SSP error type."""

from __future__ import annotations

from ..errors import HerError

__all__ = ["SspError"]


class SspError(HerError, ValueError):
    """An SSP that cannot be read, validated or run; the message names file, element and problem."""
