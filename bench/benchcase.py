"""Registration of benchmark cases (see run.py)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass

__all__ = ["REGISTRY", "Case", "Figure", "case", "cpu_s"]


@dataclass(frozen=True)
class Figure:
    name: str
    value: float
    unit: str
    baseline: float | None = None
    baseline_name: str = ""
    goal: str = ""

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "value": self.value, "unit": self.unit,
                "baseline": self.baseline, "baseline_name": self.baseline_name,
                "goal": self.goal}


@dataclass(frozen=True)
class Case:
    name: str
    doc: str
    fn: Callable[[], Iterable[Figure]]


REGISTRY: list[Case] = []


def case(name: str) -> Callable[[Callable[[], Iterable[Figure]]], Callable[[], Iterable[Figure]]]:
    def deco(fn: Callable[[], Iterable[Figure]]) -> Callable[[], Iterable[Figure]]:
        REGISTRY.append(Case(name, (fn.__doc__ or "").strip().split("\n")[0], fn))
        return fn
    return deco


def cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far, s (``/proc/PID/stat``)."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
