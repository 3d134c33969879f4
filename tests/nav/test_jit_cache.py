"""numba's cache and the modules compiled into a cached function (ins_nav_core.jit_cache).

numba keys a cached function on its own file: an edit of a ``register_jitable`` helper in
another module (``righting.py`` for ``step.navigate_block``) is not seen, and the old machine
code is served. A tiny package in ``tmp_path`` shows both: without the check the edit is
ignored, with it the next process compiles the edit.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ins_nav_core import jit_cache, step

_MAIN = """
import sys
from pathlib import Path
from numba import njit
from numba.core.dispatcher import Dispatcher
import dep

@njit(cache=True)
def g():
    return dep.f()

if sys.argv[1] == "check":
    from ins_nav_core import jit_cache
    jit_cache.invalidate_if_stale([g], jit_cache.jitted_sources(Path(__file__).parent))
print(g())
"""


def _dep(value: float) -> str:
    return textwrap.dedent(f"""
        from numba.extending import register_jitable

        @register_jitable
        def f():
            return {value}
        """)


def _run(pkg: Path, mode: str) -> str:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(pkg / "cache"))
    env.pop("NUMBA_DISABLE_JIT", None)
    res = subprocess.run([sys.executable, str(pkg / "main.py"), mode], capture_output=True,
                         text=True, env=env, timeout=120, check=True)
    return res.stdout.strip()


@pytest.mark.parametrize("mode", ["check", "plain"])
def test_an_edit_of_a_helper_module_reaches_the_cached_function(tmp_path: Path,
                                                                mode: str) -> None:
    (tmp_path / "main.py").write_text(_MAIN)
    (tmp_path / "dep.py").write_text(_dep(1.0))
    assert _run(tmp_path, mode) == "1.0"
    assert _run(tmp_path, mode) == "1.0"  # from the cache
    (tmp_path / "dep.py").write_text(_dep(2.0))
    # numba alone serves the stale code; the check makes it compile the edit
    assert _run(tmp_path, mode) == ("2.0" if mode == "check" else "1.0")
    assert _run(tmp_path, mode) == ("2.0" if mode == "check" else "1.0")


def test_the_navigation_fingerprints_every_module_that_uses_numba() -> None:
    here = Path(step.__file__).parent
    names = {p.name for p in jit_cache.jitted_sources(here)}
    assert {"step.py", "righting.py", "mechanisation.py", "errors_model.py", "state.py",
            "attitude.py"} <= names
    assert "core.py" not in names  # plain Python: an edit there needs no recompilation
    if not os.environ.get("NUMBA_DISABLE_JIT"):
        stamp = Path(step.navigate_block._cache._cache_path) / "ins_nav_core.sources.sha256"
        assert stamp.read_text().strip() == jit_cache.source_fingerprint(
            jit_cache.jitted_sources(here))
