"""What the navigation core gives back (pure): one solution (:class:`NavOutput`), a block of
them as named float rows (:class:`NavBlock`), and the core's counters (:class:`NavCounters`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.attitude import Quat
from ins_nav_core.state import view_covariance, view_solution

__all__ = ["NavBlock", "NavCounters", "NavOutput"]


@dataclass(frozen=True, slots=True)
class NavOutput:
    """The solution at one IMU sample (what ins/odom, imu/data and ins/attitude carry)."""

    t_ns: int
    pos_n_m: tuple[float, float, float]
    vel_n_m_s: tuple[float, float, float]
    vel_b_m_s: tuple[float, float, float]
    quat_nb: Quat
    euler_rad: tuple[float, float, float]
    rate_b_rad_s: tuple[float, float, float]
    accel_b_m_s2: tuple[float, float, float]
    pose_cov: list[float]
    twist_cov: list[float]
    attitude_cov: list[float]
    rate_cov: list[float]
    accel_cov: list[float]


@dataclass(slots=True)  # not frozen: a frozen dataclass's __init__ costs 0.66 µs, a sixth of
class NavBlock:         # a single-sample add_imu_block (bench nav_core_per_sample)
    """Solutions of a block of samples (:meth:`NavCore.add_imu_block`), row ``i`` for input ``i``.

    ``valid[i]`` is False where the sample gave no solution (initialising, rejected). ``out``
    (N, 22) and ``cov`` (N, 83) are float rows in the layouts :data:`ins_nav_core.state.SOLUTION`
    and :data:`~ins_nav_core.state.COVARIANCE`; :attr:`solution` and :attr:`covariance` are the
    same rows with named fields (``blk.solution["quat_nb"]``).
    """

    t_ns: NDArray[np.int64]
    valid: NDArray[np.bool_]
    out: NDArray[np.float64]
    cov: NDArray[np.float64]

    @property
    def solution(self) -> NDArray[np.void]:
        return view_solution(self.out)

    @property
    def covariance(self) -> NDArray[np.void]:
        return view_covariance(self.cov)

    def output(self, i: int) -> NavOutput:
        """Row ``i`` as a :class:`NavOutput` (only where ``valid[i]``)."""
        o = self.out[i].tolist()
        c = self.cov[i].tolist()
        rv, av = c[81], c[82]
        return NavOutput(
            int(self.t_ns[i]), (o[0], o[1], o[2]), (o[3], o[4], o[5]), (o[6], o[7], o[8]),
            (o[9], o[10], o[11], o[12]), (o[13], o[14], o[15]), (o[16], o[17], o[18]),
            (o[19], o[20], o[21]), c[0:36], c[36:72], c[72:81],
            [rv, 0.0, 0.0, 0.0, rv, 0.0, 0.0, 0.0, rv],
            [av, 0.0, 0.0, 0.0, av, 0.0, 0.0, 0.0, av],
        )

    def outputs(self) -> list[NavOutput]:
        return [self.output(i) for i in np.flatnonzero(self.valid).tolist()]


@dataclass
class NavCounters:
    samples: int = 0
    outputs: int = 0
    rejected_nonfinite: int = 0
    rejected_implausible: int = 0  # outside the plausible_* ranges
    rejected_duplicate: int = 0
    resets_gap: int = 0
    resets_backwards: int = 0
    initialisations: int = 0
    init_failures: int = 0
    temperature_rejected: int = 0
