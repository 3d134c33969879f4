"""Keep numba's on-disk cache of the compiled navigation honest (pure; no rclpy).

numba keys a cached function on its own source file only: ``step.navigate_block`` is compiled
together with the ``register_jitable`` maths of ``righting.py``, ``mechanisation.py``,
``errors_model.py``, … and a change to one of those (an upgrade, a developer's edit) leaves the
old machine code in the cache, served without a word. :func:`invalidate_if_stale` closes that
gap: it fingerprints the source of every module of the package that uses numba and, when the
fingerprint differs from the one stored beside the cache, empties the cache index of the given
dispatchers, so the next call compiles the current code (and caches it again).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["invalidate_if_stale", "jitted_sources", "source_fingerprint"]

_STAMP = "ins_nav_core.sources.sha256"


def jitted_sources(package_dir: Path) -> list[Path]:
    """The modules of ``package_dir`` that use numba (their code may be compiled into another
    module's cached function)."""
    out = []
    for path in sorted(package_dir.glob("*.py")):
        text = path.read_text(encoding="utf-8", errors="replace")
        if "from numba" in text or "import numba" in text:
            out.append(path)
    return out


def source_fingerprint(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths, key=lambda p: p.name):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def invalidate_if_stale(dispatchers: Iterable[Any], sources: Iterable[Path]) -> bool:
    """Empty the cache index of ``dispatchers`` (numba ``@njit(cache=True)`` functions) when
    ``sources`` changed since the cache was written; returns whether it did. Functions without
    a cache (``NUMBA_DISABLE_JIT=1``, no ``cache=True``) and a cache directory that cannot be
    written (numba then compiles in every process anyway) are left alone."""
    caches = [c for d in dispatchers if (c := getattr(d, "_cache", None)) is not None
              and hasattr(c, "_cache_path")]
    if not caches:
        return False
    fp = source_fingerprint(sources)
    stale = False
    for cache_dir in sorted({str(c._cache_path) for c in caches}):
        stamp = Path(cache_dir) / _STAMP
        try:
            if stamp.read_text().strip() == fp:
                continue
        except OSError:
            pass  # no stamp yet: the cache (if any) predates this check
        stale = True
        for c in caches:
            if str(c._cache_path) == cache_dir:
                # numba found the directory writable; if it no longer is, numba compiles anyway
                with contextlib.suppress(OSError):
                    c.flush()
        try:
            Path(cache_dir).mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=cache_dir, prefix=".stamp-")
            with os.fdopen(fd, "w") as f:
                f.write(fp + "\n")
            os.replace(tmp, stamp)
        except OSError:
            pass
    return stale
