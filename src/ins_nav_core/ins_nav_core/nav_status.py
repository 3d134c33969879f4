"""The navigation's ``/diagnostics`` status, from the core alone (pure; no rclpy).

``strapdown_node`` publishes it every ``diagnostics_period_s`` (adding what only the node
knows: the samples lost before it) and ``ins replay`` writes it into the output bag at the same
period of the bag's time, so a replayed run has the diagnostics the live node would have had.
Levels are the numbers of ``diagnostic_msgs/DiagnosticStatus`` (0 OK, 1 WARN).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ins_nav_core.core import NavCore

__all__ = ["OK", "WARN", "navigation_status"]

OK, WARN = 0, 1


def navigation_status(core: NavCore) -> tuple[int, str, dict[str, object]]:
    """(level, message, key values) of the navigation as it stands."""
    from ins_nav_core.core import NavPhase

    st = core.status()
    t_last = core.t_prev_ns
    temp_ok = t_last is not None and core.temperature_ok(t_last)
    level, message = OK, str(st["phase"])
    if core.phase is not NavPhase.NAVIGATING:
        level = WARN
        if st["last_init"] and st["init_failures"]:
            message += f" (last window: {st['last_init']})"
    if core.near_singularity:
        level = WARN
        message = "Euler mechanisation near pitch ±90°: stepping on a quaternion (singular)"
    if core.comp_model is not None and not temp_ok:
        level = WARN
        message += "; no imu/temperature: temperature compensation off"
    st["temperature_stream"] = temp_ok
    return level, message, st
