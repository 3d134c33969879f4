"""The board's mounting on the vehicle and the TF output (pure; no rclpy).

The navigation solves the pose of ``imu_link`` (the board) in ``odom``: ``C_ni`` (``quat_nb`` of
the solution rows) and ``p_ni``. The ``mounting`` parameter is the static transform
``base_link`` → ``imu_link`` as tf2 has it: the board's origin in ``base_link`` coordinates
``t_bi`` (m) and its orientation ``C_bi`` from roll, pitch, yaw (rad; fixed axes x, y, z, i.e.
``C_bi = Rz(yaw)·Ry(pitch)·Rx(roll)``, REP-103), so a point ``x_i`` of the board is
``C_bi·x_i + t_bi`` in ``base_link``. The vehicle's pose and twist follow (``ω`` the body rate):

    C_nb = C_ni · C_biᵀ                  p_nb = p_ni − C_nb · t_bi
    v_b  = C_bi · v_i − ω_b × t_bi       ω_b  = C_bi · ω_i          (v_i, v_b in body axes)
    v_nb = C_nb · v_b

Covariances to first order: an attitude error δθ (in ``odom``) is the same for both frames and
moves the vehicle's origin by ``[r]×·δθ`` with ``r = C_nb·t_bi``, so the pose covariance is
``J P Jᵀ`` with ``J = [[I, [r]×], [0, I]]``; the twist covariance (in body axes) is ``J P Jᵀ``
with ``J = [[C_bi, [t_bi]×·C_bi], [0, C_bi]]``.

``odom``'s origin stays where the navigation puts it, the board's position at initialisation
(so ``ins/datum`` is unchanged): with a lever arm the vehicle starts at ``−C_nb·t_bi``.
:class:`TfEncoder` writes the CDR bytes of tf2_msgs/TFMessage with one transform per message,
the layout ``rclpy.serialization`` gives (``tests/nav/test_tf.py``).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_common.errors import ConfigError
from ins_nav_core.state import COVARIANCE, SOLUTION

__all__ = ["Frames", "Mounting", "TfEncoder", "quat_from_rpy"]

Float = NDArray[np.float64]


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of ``Rz(yaw)·Ry(pitch)·Rx(roll)`` (tf2's ``setRPY``)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _quat_matrix(q: tuple[float, float, float, float]) -> Float:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _skew(v: Float) -> Float:
    """[v]× for rows of vectors (N, 3) -> (N, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], 1),
                     np.stack([v[:, 2], z, -v[:, 0]], 1),
                     np.stack([-v[:, 1], v[:, 0], z], 1)], 1)


def _quat_mul(a: Float, b: Float) -> Float:
    """Hamilton products of (N, 4) rows (w, x, y, z) with one quaternion ``b`` (4,)."""
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], 1)


def _cols(name: str, dtype: np.dtype) -> slice:
    """Column range of a field in the plain float rows of ``dtype``."""
    fld = dtype.fields
    assert fld is not None
    sub, off = fld[name][0], fld[name][1]
    return slice(off // 8, off // 8 + sub.itemsize // 8)


_POS, _VEL_N = _cols("pos_enu_m", SOLUTION), _cols("vel_enu_m_s", SOLUTION)
_VEL_B, _QUAT = _cols("vel_b_m_s", SOLUTION), _cols("quat_nb", SOLUTION)
_RATE = _cols("rate_b_rad_s", SOLUTION)
_POSE, _TWIST = _cols("pose", COVARIANCE), _cols("twist", COVARIANCE)


@dataclass(frozen=True, slots=True)
class Mounting:
    """``base_link`` → ``imu_link``: translation (m) and roll, pitch, yaw (rad)."""

    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @staticmethod
    def from_param(value: list[float] | tuple[float, ...]) -> Mounting:
        """From the ``mounting`` parameter ``[x, y, z, roll, pitch, yaw]``."""
        v = [float(x) for x in value]
        if len(v) != 6 or not all(math.isfinite(x) for x in v):
            raise ValueError(f"mounting must be 6 finite numbers [x, y, z, roll, pitch, yaw], "
                             f"got {list(value)!r}")
        return Mounting((v[0], v[1], v[2]), (v[3], v[4], v[5]))

    @property
    def is_identity(self) -> bool:
        return not any(self.translation_m) and not any(self.rpy_rad)

    @property
    def quat_bi(self) -> tuple[float, float, float, float]:
        """(w, x, y, z) of C_bi."""
        return quat_from_rpy(*self.rpy_rad)

    def apply(self, out: Float, cov: Float) -> tuple[Float, Float]:
        """Solution and covariance rows of the board turned into the vehicle's (new arrays;
        the inputs are returned as they are for the identity mounting)."""
        if self.is_identity or len(out) == 0:
            return out, cov
        q_bi = np.array(self.quat_bi)
        c_bi = _quat_matrix(self.quat_bi)
        t_b = np.array(self.translation_m)
        res, rc = out.copy(), cov.copy()
        q_nb = _quat_mul(out[:, _QUAT], q_bi * np.array([1.0, -1.0, -1.0, -1.0]))
        q_nb /= np.linalg.norm(q_nb, axis=1, keepdims=True)
        c_nb = np.stack([_quat_matrix(tuple(q)) for q in q_nb.tolist()])
        r_n = c_nb @ t_b  # (N, 3): the board's offset from the vehicle's origin, in odom
        rate_b = out[:, _RATE] @ c_bi.T
        vel_b = out[:, _VEL_B] @ c_bi.T - np.cross(rate_b, t_b)
        res[:, _QUAT] = q_nb
        res[:, _POS] = out[:, _POS] - r_n
        res[:, _VEL_B] = vel_b
        res[:, _VEL_N] = np.einsum("nij,nj->ni", c_nb, vel_b)
        res[:, _RATE] = rate_b
        n = len(out)
        jp = np.tile(np.eye(6), (n, 1, 1))
        jp[:, 0:3, 3:6] = _skew(r_n)
        pose = cov[:, _POSE].reshape(n, 6, 6)
        rc[:, _POSE] = (jp @ pose @ jp.transpose(0, 2, 1)).reshape(n, 36)
        jt = np.zeros((6, 6))
        jt[0:3, 0:3] = c_bi
        jt[0:3, 3:6] = _skew(t_b[None, :])[0] @ c_bi
        jt[3:6, 3:6] = c_bi
        twist = cov[:, _TWIST].reshape(n, 6, 6)
        rc[:, _TWIST] = (jt @ twist @ jt.T).reshape(n, 36)
        return res, rc


@dataclass(frozen=True, slots=True)
class Frames:
    """The frame parameters of ``strapdown_node`` (and ``ins replay``), checked."""

    odom: str
    base: str
    imu: str
    mounting: Mounting
    publish_tf: bool

    @staticmethod
    def from_params(p: dict[str, Any]) -> Frames:
        """From validated parameter values; a bad one raises ConfigError naming it."""
        names = {}
        for key in ("odom_frame", "base_frame", "imu_frame"):
            name = str(p[key]).strip()
            if not name or name.startswith("/") or " " in name:
                raise ConfigError(f"parameter '{key}' must be a frame name without a leading "
                                  f"'/' or spaces (tf2's rule), got {p[key]!r}")
            names[key] = name
        if len(set(names.values())) != 3:
            raise ConfigError(f"odom_frame, base_frame and imu_frame must differ, got "
                              f"{', '.join(names.values())}")
        try:
            mounting = Mounting.from_param(p["mounting"])
        except ValueError as exc:
            raise ConfigError(f"parameter 'mounting': {exc}") from None
        return Frames(names["odom_frame"], names["base_frame"], names["imu_frame"], mounting,
                      bool(p["publish_tf"]))


def _cdr_string(buf: bytearray, text: str) -> None:
    while len(buf) % 4:
        buf.append(0)
    raw = text.encode() + b"\0"
    buf += struct.pack("<I", len(raw)) + raw


class TfEncoder:
    """CDR (little endian) of tf2_msgs/TFMessage holding one TransformStamped ``parent`` →
    ``child``: a byte template with the stamp and the seven doubles filled in per message."""

    def __init__(self, parent: str, child: str) -> None:
        head = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR little endian
        body = bytearray(struct.pack("<I", 1))  # one transform
        self._stamp_at = len(head) + len(body)
        body += b"\0" * 8  # stamp: sec, nanosec
        _cdr_string(body, parent)
        _cdr_string(body, child)
        while len(body) % 8:
            body.append(0)
        self._values_at = len(head) + len(body)
        self._template = bytes(head + body + b"\0" * 56)

    def encode(self, t_ns: NDArray[np.int64], pos: Float, quat_wxyz: Float) -> list[bytes]:
        """One message per row: the child frame at ``pos`` with orientation ``quat_wxyz``."""
        res = []
        xyzw = np.asarray(quat_wxyz)[:, [1, 2, 3, 0]]
        vals = np.concatenate([np.asarray(pos, dtype=np.float64), xyzw], axis=1)
        for t, row in zip(np.asarray(t_ns).tolist(), vals, strict=True):
            buf = bytearray(self._template)
            sec, nsec = divmod(int(t), 1_000_000_000)
            struct.pack_into("<iI", buf, self._stamp_at, sec, nsec)
            buf[self._values_at:self._values_at + 56] = row.tobytes()
            res.append(bytes(buf))
        return res

    def encode_one(self, t_ns: int, pos: tuple[float, float, float],
                   quat_wxyz: tuple[float, float, float, float]) -> bytes:
        return self.encode(np.array([t_ns]), np.array([pos]), np.array([quat_wxyz]))[0]
