"""Errors of the calibration tools: one line a user can act on (STYLE.md §8)."""

from __future__ import annotations

from ins_common.errors import InsError

__all__ = ["CalibError"]


class CalibError(InsError):
    """A bag or a recording that cannot be used for the calibration asked for."""

    exit_code = 1
