"""TF and the board's mounting: /tf bytes, the vehicle's pose from the board's, the node's TF.

The expectation for a mounted board (written down once): the simulator's truth is the pose of
the board (``imu_link``) — ``C_ni`` and ``p_ni`` in ENU. The vehicle (``base_link``) carries the
board at ``t_bi`` with orientation ``C_bi`` (the ``mounting``), so the vehicle's pose is
``C_nb = C_ni·C_biᵀ`` and ``p_nb = p_ni − C_nb·t_bi``. ``odom``'s origin is the board's position
at initialisation (the navigation's origin, which ``ins/datum`` names), so the truth of
``ins/odom`` is ``p_ni(t) − p_ni(t_init) − C_nb(t)·t_bi`` and ``C_ni(t)·C_biᵀ``; a perfect IMU
gives it to the mechanisation's accuracy. Without the mounting applied, ``ins/odom`` would be
off by the lever arm (about its length), far above the tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from navdata import aided_params, perfect_imu
from rosnav import node_rig

from ins_common.errors import ConfigError
from ins_nav_core.core import NavCore
from ins_nav_core.mounting import Frames, Mounting, TfEncoder, quat_from_rpy
from ins_nav_core.outputs import OutputStage
from ins_nav_core.params import NavConfig
from ins_sim.trajectory import make_trajectory

MOUNT = [0.8, -0.3, 0.4, 0.05, -0.1, 0.6]  # x, y, z m, roll, pitch, yaw rad


def _mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _angle(qa: np.ndarray, qb: np.ndarray) -> float:
    return 2.0 * math.acos(min(1.0, abs(float(np.dot(qa, qb)))))


def test_tf_bytes_are_rclpy_serialisation() -> None:
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    for parent, child in [("odom", "base_link"), ("robot1/odom", "robot1/base_link"),
                          ("o", "ab"), ("map_xyz", "b")]:
        enc = TfEncoder(parent, child)
        t_ns = 1_700_000_123_456_789_012
        pos, q = (1.5, -2.25, 3.0), (0.9, 0.1, -0.3, 0.2)
        data = enc.encode_one(t_ns, pos, q)
        ref = TFMessage()
        ts = TransformStamped()
        ts.header.stamp.sec, ts.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        ts.header.frame_id, ts.child_frame_id = parent, child
        tr = ts.transform
        tr.translation.x, tr.translation.y, tr.translation.z = pos
        tr.rotation.w, tr.rotation.x, tr.rotation.y, tr.rotation.z = q
        ref.transforms = [ts]
        # same length and layout (rclpy leaves its alignment padding uninitialised, so the
        # bytes are compared through a round trip, and the padding-free tail directly)
        want = serialize_message(ref)
        assert len(data) == len(want) and data[-56:] == want[-56:]
        assert deserialize_message(data, TFMessage) == ref


def test_rpy_follows_tf2_convention() -> None:
    """Rz(yaw)·Ry(pitch)·Rx(roll): yaw alone turns x into y; roll alone turns y into z."""
    m = _mat(np.array(quat_from_rpy(0.0, 0.0, math.pi / 2)))
    assert np.allclose(m @ [1, 0, 0], [0, 1, 0])
    m = _mat(np.array(quat_from_rpy(math.pi / 2, 0.0, 0.0)))
    assert np.allclose(m @ [0, 1, 0], [0, 0, 1])
    r, p, y = 0.3, -0.4, 1.1
    rz = _mat(np.array(quat_from_rpy(0, 0, y)))
    ry = _mat(np.array(quat_from_rpy(0, p, 0)))
    rx = _mat(np.array(quat_from_rpy(r, 0, 0)))
    assert np.allclose(_mat(np.array(quat_from_rpy(r, p, y))), rz @ ry @ rx)


def _rows(q_ni: np.ndarray, p_ni: np.ndarray, v_i: np.ndarray, w_i: np.ndarray) -> np.ndarray:
    out = np.zeros((1, 22))
    out[0, 0:3], out[0, 6:9], out[0, 9:13], out[0, 16:19] = p_ni, v_i, q_ni, w_i
    out[0, 3:6] = _mat(q_ni) @ v_i
    return out


def test_lever_arm_of_a_vehicle_turning_on_the_spot() -> None:
    """The vehicle turns about its own z at 0.5 rad/s at the origin: the board, 0.8 m ahead and
    turned, moves on a circle; moved back through the mounting, the vehicle stands still."""
    m = Mounting.from_param(MOUNT)
    c_bi, t_b = _mat(np.array(m.quat_bi)), np.array(MOUNT[:3])
    yaw = 0.7
    q_nb = np.array(quat_from_rpy(0.0, 0.0, yaw))
    c_nb = _mat(q_nb)
    w_b = np.array([0.0, 0.0, 0.5])
    c_ni = c_nb @ c_bi
    q_ni = np.array(quat_from_rpy(0, 0, 0))  # replaced below by the matrix's quaternion
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(c_ni).as_quat()
    q_ni = np.array([w, x, y, z])
    p_ni = c_nb @ t_b  # vehicle at the origin
    v_i = c_bi.T @ np.cross(w_b, t_b)  # the board's velocity in its own axes
    w_i = c_bi.T @ w_b
    cov = np.zeros((1, 83))
    cov[0, 0:36] = np.diag([1.0, 1.0, 1.0, 0.01, 0.01, 0.01]).ravel()
    cov[0, 36:72] = np.diag([0.1, 0.1, 0.1, 0.001, 0.001, 0.001]).ravel()
    out, vcov = m.apply(_rows(q_ni, p_ni, v_i, w_i), cov)
    assert np.allclose(out[0, 0:3], 0.0, atol=1e-12)
    assert np.allclose(out[0, 6:9], 0.0, atol=1e-12)  # vehicle velocity in base_link
    assert np.allclose(out[0, 3:6], 0.0, atol=1e-12)
    assert np.allclose(out[0, 16:19], w_b)
    assert _angle(out[0, 9:13], q_nb) < 1e-6
    # a yaw error moves the vehicle's origin sideways by the lever arm: more position variance
    pose = vcov[0, 0:36].reshape(6, 6)
    assert np.all(np.linalg.eigvalsh(pose) > -1e-12)
    assert pose[0, 0] + pose[1, 1] > 2.0
    assert np.allclose(pose, pose.T)


def test_identity_mounting_leaves_the_rows() -> None:
    out, cov = np.random.default_rng(0).normal(size=(4, 22)), np.zeros((4, 83))
    a, b = Mounting().apply(out, cov)
    assert a is out and b is cov


@pytest.mark.parametrize("bad", [
    {"mounting": [0.0] * 5}, {"odom_frame": "/odom"}, {"base_frame": ""},
    {"imu_frame": "base_link"}, {"mounting": [0, 0, 0, 0, 0, float("nan")]},
])
def test_bad_frame_parameters_are_refused(bad: dict[str, object]) -> None:
    p = aided_params(**bad)
    with pytest.raises(ConfigError, match=next(iter(bad)).split("_")[0]):
        Frames.from_params(p)


def test_mounted_board_odometry_is_the_vehicle_pose_of_the_truth() -> None:
    """Perfect IMU of the gyrating board through the core and the output stage with a mounting:
    ins/odom and /tf give the vehicle pose the truth implies (module docstring)."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from tf2_msgs.msg import TFMessage

    params = aided_params(gps_aiding=False, zupt=False, nhc=False, righting=False,
                          compensation=False, mechanisation="quaternion", init_duration_s=5.0)
    core = NavCore(NavConfig.from_params(params), None)
    data = perfect_imu(make_trajectory("gyrating"), 30.0)
    assert data.truth is not None
    blk = core.add_imu_block(data.t_ns, np.hstack([data.accel, data.rate]))
    frames = Frames.from_params({**params, "mounting": MOUNT, "odom_frame": "robot1/odom",
                                 "base_frame": "robot1/base_link"})
    stage = OutputStage(frames.odom, frames.base, 1, 10.0, mounting=frames.mounting,
                        publish_tf=True)
    enc = stage.encode(blk, ["imu_link"] * len(blk.t_ns))
    assert len(enc.odom) == len(enc.tf) > 6000
    idx = enc.index
    odom = [deserialize_message(b, Odometry) for b in enc.odom[::50]]
    tfs = [deserialize_message(b, TFMessage).transforms[0] for b in enc.tf[::50]]
    rows = idx[::50]
    tr = data.truth
    origin = tr.pos_n_m[idx[0]]
    c_bi, t_b = _mat(np.array(frames.mounting.quat_bi)), np.array(MOUNT[:3])
    worst_p = worst_a = lever_seen = 0.0
    for m, tf, r in zip(odom, tfs, rows.tolist(), strict=True):
        c_nb = _mat(tr.quat_nb[r]) @ c_bi.T
        want_p = tr.pos_n_m[r] - origin - c_nb @ t_b
        pp, qq = m.pose.pose.position, m.pose.pose.orientation
        got_p = np.array([pp.x, pp.y, pp.z])
        got_q = np.array([qq.w, qq.x, qq.y, qq.z])
        worst_p = max(worst_p, float(np.linalg.norm(got_p - want_p)))
        worst_a = max(worst_a, float(np.degrees(np.arccos(np.clip(
            (np.trace(_mat(got_q).T @ c_nb) - 1) / 2, -1, 1)))))
        lever_seen = max(lever_seen, float(np.linalg.norm(
            (tr.pos_n_m[r] - origin) - want_p)))
        t = tf.transform
        assert (tf.header.frame_id, tf.child_frame_id) == ("robot1/odom", "robot1/base_link")
        assert (t.translation.x, t.translation.y, t.translation.z) == (pp.x, pp.y, pp.z)
        assert (t.rotation.w, t.rotation.z) == (qq.w, qq.z)
        assert tf.header.stamp == m.header.stamp
        assert m.child_frame_id == "robot1/base_link"
    assert worst_p < 0.2, worst_p  # the perfect-IMU gyrating tolerance of test_mechanisation
    assert worst_a < 0.01, worst_a
    assert lever_seen > 0.8  # the board's own pose would be off by the lever arm


@pytest.mark.integration
def test_node_broadcasts_tf_and_the_static_mounting() -> None:
    """The live node: /tf at every ins/odom (same stamps and pose, prefixed frames, tf2's QoS with
    ins/odom's history depth) and the latched /tf_static base → imu from the mounting, received by a
    late subscriber."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage

    frames = {"odom_frame": "robot1/odom", "base_frame": "robot1/base_link",
              "imu_frame": "robot1/imu_link"}
    data = perfect_imu(make_trajectory("static_level"), 7.0)
    with node_rig(init_duration_s=2.0, mounting=MOUNT, **frames) as rig:
        tf: list[TFMessage] = []
        static: list[TFMessage] = []
        pub_tf = rig.nav.pub_tf
        # tf2's broadcaster keeps 100; /tf goes out with every ins/odom and keeps its history
        assert pub_tf.qos_profile.depth == rig.nav.pub_odom.qos_profile.depth >= 100
        assert pub_tf.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert pub_tf.qos_profile.durability == DurabilityPolicy.VOLATILE
        rig.test.create_subscription(TFMessage, "/tf", rig._add(tf), QoSProfile(depth=5000))
        rig.test.create_subscription(
            TFMessage, "/tf_static", rig._add(static),
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        assert rig.wait_for(lambda: bool(static), 10.0), "no /tf_static"
        rig.publish(data.t_ns, data.accel, data.rate)
        # 5 s navigated, ins/odom (and /tf) at the default 100 Hz
        assert rig.wait_for(lambda: len(rig.odom) > 450 and len(tf) >= len(rig.odom), 30.0)
        s = static[0].transforms[0]
        assert (s.header.frame_id, s.child_frame_id) == ("robot1/base_link", "robot1/imu_link")
        tr, ro = s.transform.translation, s.transform.rotation
        assert np.allclose([tr.x, tr.y, tr.z], MOUNT[:3])
        assert np.allclose([ro.w, ro.x, ro.y, ro.z], quat_from_rpy(*MOUNT[3:]), atol=1e-12)
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in rig.odom}
        assert len(tf) == len(rig.odom)
        for msg in tf[::100]:
            t = msg.transforms[0]
            assert (t.header.frame_id, t.child_frame_id) == ("robot1/odom", "robot1/base_link")
            o = by_stamp[(t.header.stamp.sec, t.header.stamp.nanosec)]
            assert o.header.frame_id == "robot1/odom"
            assert t.transform.translation.x == o.pose.pose.position.x
            assert t.transform.rotation.z == o.pose.pose.orientation.z
        # at rest, the vehicle sits at minus the lever arm (odom's origin is the board's start)
        last = rig.odom[-1].pose.pose.position
        c_nb = _mat(np.array([rig.odom[-1].pose.pose.orientation.w,
                              rig.odom[-1].pose.pose.orientation.x,
                              rig.odom[-1].pose.pose.orientation.y,
                              rig.odom[-1].pose.pose.orientation.z]))
        assert np.allclose([last.x, last.y, last.z], -(c_nb @ np.array(MOUNT[:3])), atol=0.05)


def test_publish_tf_false_creates_no_tf_publisher() -> None:
    with node_rig(publish_tf=False) as rig:
        assert rig.nav.pub_tf is None
