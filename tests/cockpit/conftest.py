"""Fixtures of the cockpit tests (defined in cockpit_fixtures.py, importable from here)."""

from __future__ import annotations

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

from cockpit_fixtures import browser, cockpit, console_errors, fake_graph  # noqa: E402

__all__ = ["browser", "cockpit", "console_errors", "fake_graph"]
