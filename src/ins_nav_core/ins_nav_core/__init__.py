"""Strapdown inertial navigation (pure core) and its ROS 2 node.

The paper's 'Espresso' navigation — temperature compensation, Euler-angle (or quaternion)
mechanisation, gravity-vector righting — and a GPS-aided error-state Kalman filter (GPS
position and velocity, zero-velocity updates, a non-holonomic constraint). Everything but
``strapdown_node`` runs without rclpy.

Vocabulary (every module): frames ``_b`` = ``imu_link`` (x forward, y left, z up) and
``_n``/``_enu`` = ``odom`` (x east, y north, z up, origin at initialisation); ``quat_nb`` is
(w, x, y, z) and rotates body vectors into ENU, ``c_nb`` the same as a row-major 3×3; paper
angles (bank α, pitch β, heading γ) in rad; SI units; stamps are integer ns (``t_ns``). The
error state is (δp, δv, φ, δb_a, δb_g, δs_g), true − estimated (δs_g: the gyros' relative
scale-factor errors).

Public surface: :class:`NavCore` (feed :meth:`NavCore.add_imu_block`, ``add_temperature``,
``add_gps_fix``, ``add_gps_velocity``; get :class:`NavBlock` rows), :class:`NavConfig` /
:func:`build_core` from the node's parameters (:data:`PARAMS`), :class:`GpsFix` and
:class:`GpsVelocity` (the filter's measurements), :class:`TemperatureHold` (samples waiting for
the temperature of their stamp) and :class:`OutputStage` (solutions → messages). The step maths
is in :mod:`.attitude`, :mod:`.mechanisation`, :mod:`.righting`, :mod:`.errors_model`, composed
once in :mod:`.step` on the named state of :mod:`.state`.
"""

from ins_nav_core.aiding import GpsFix, GpsVelocity
from ins_nav_core.core import NavBlock, NavCore, NavOutput, NavPhase
from ins_nav_core.hold import TemperatureHold
from ins_nav_core.outputs import OutputStage
from ins_nav_core.params import PARAMS, NavConfig, build_core

__all__ = [
    "PARAMS", "GpsFix", "GpsVelocity", "NavBlock", "NavConfig", "NavCore", "NavOutput",
    "NavPhase", "OutputStage", "TemperatureHold", "build_core",
]
