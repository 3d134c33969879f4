"""Error classes shared by the INS packages.

Every error a user can hit derives from :class:`InsError` and carries a one-line message that
says what happened and what to do. Node runners print that line and exit non-zero instead of
showing a traceback.
"""

__all__ = ["ConfigError", "InsError", "SourceUnavailableError"]


class InsError(Exception):
    """Base class of the project's user-facing errors."""

    exit_code = 1


class ConfigError(InsError):
    """A parameter or configuration file is invalid (names the parameter or the file)."""

    exit_code = 2


class SourceUnavailableError(InsError):
    """A data source (DAQ card, serial port, bag) cannot be opened."""

    exit_code = 3
