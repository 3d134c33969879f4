"""Benchmark runner: ``python bench/run.py [-k PATTERN] [--json OUT]``.

Every ``bench/bench_*.py`` module registers cases with :func:`benchcase.case`; each case returns
:class:`benchcase.Figure` rows (a value, its unit, and where it has one the baseline measured in the
same invocation and the goal). The runner prints one table and writes the figures as JSON
(default ``bench/results/latest.json``). Run it inside the project environment
(``source scripts/env.sh``), which also sets localhost-only DDS discovery.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

import benchcase  # noqa: E402


def _load_modules() -> None:
    for path in sorted(HERE.glob("bench_*.py")):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.3g}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-k", default="*", help="glob over case names (default: all)")
    ap.add_argument("--json", default=str(HERE / "results" / "latest.json"))
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    args = ap.parse_args()
    _load_modules()
    cases = [c for c in benchcase.REGISTRY if fnmatch.fnmatch(c.name, args.k)]
    if args.list:
        for c in cases:
            print(f"{c.name:32s} {c.doc}")
        return 0
    rows: list[dict[str, object]] = []
    for c in cases:
        print(f"[bench] {c.name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        for fig in c.fn():
            rows.append({"case": c.name, **fig.as_dict()})
        print(f"[bench] {c.name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    header = ("case", "figure", "value", "unit", "baseline", "goal")
    table = [header] + [
        (str(r["case"]), str(r["name"]), _fmt(r["value"]), str(r["unit"]),  # type: ignore[arg-type]
         _fmt(r["baseline"]), str(r["goal"] or "-"))  # type: ignore[arg-type]
        for r in rows
    ]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    for i, row in enumerate(table):
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)))
        if i == 0:
            print("  ".join("-" * w for w in widths))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.platform(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    out.write_text(json.dumps({"meta": meta, "figures": rows}, indent=2))
    print(f"[bench] figures written to {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
