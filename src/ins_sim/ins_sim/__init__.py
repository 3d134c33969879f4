"""Pure truth trajectories (static, tilted, gyrating hand motion, turntable, car drive) shared by
the simulated sensor board and the simulated GPS receiver.

Vocabulary: ``_n`` = ENU of the scenario's origin (x east, y north, z up), ``_b`` = the board's
``imu_link``; ``quat_nb`` (w, x, y, z) rotates body vectors into ENU; paper angles (bank α,
pitch β, heading γ) in rad; time in s from the scenario's start; SI units. Geodesy on WGS-84
(:mod:`.geodesy`).

Public surface: :func:`make_trajectory` (:data:`SCENARIOS`) → :class:`Trajectory`, whose
``sample(t)`` gives a :class:`TruthState`; :func:`geodetic_to_enu`, :func:`enu_to_geodetic`.
"""

from __future__ import annotations

from ins_common.lazy import lazy_exports

_EXPORTS = {
    "SCENARIOS": "ins_sim.trajectory", "Trajectory": "ins_sim.trajectory",
    "TruthState": "ins_sim.trajectory", "make_trajectory": "ins_sim.trajectory",
    "geodetic_to_enu": "ins_sim.geodesy", "enu_to_geodetic": "ins_sim.geodesy",
}
__all__, __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
