"""Errors of the bag package (all one-line, user-facing :class:`ins_common.errors.InsError`)."""

from __future__ import annotations

from ins_common.errors import InsError

__all__ = ["BagError", "BagFormatError", "BagWriteError", "SchemaNotFoundError"]


class BagError(InsError):
    """Base class of bag errors (cannot open, cannot write, not a bag)."""

    exit_code = 3


class BagFormatError(BagError):
    """The file is not an MCAP bag or is damaged beyond what can be read."""


class BagWriteError(BagError):
    """The bag cannot be created or written (path, permissions, disk full)."""


class SchemaNotFoundError(BagError):
    """No installed ``.msg`` definition for a message type (or one of its fields)."""
