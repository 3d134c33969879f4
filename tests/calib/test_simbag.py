"""Simulated recordings: CDR equal to rclpy's, bags that load back exactly, topic discovery,
and the new ins_sim scenarios (tumble, rate table) do what the calibration expects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from calibdata import G, run_ins
from ins_calib.errors import CalibError
from ins_calib.recording import load_recording
from ins_calib.simbag import (
    encode_imu,
    encode_string,
    encode_temperature,
    simulate,
    to_recording,
    write_bag,
)
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import String

from ins_bag.qos import OfferedQos
from ins_bag.writer import BagWriter
from ins_sim.trajectory import TUMBLE_POSES_DEG, make_trajectory


def _same_except_padding(a: bytes, b: bytes, padding: list[int]) -> bool:
    if len(a) != len(b):
        return False
    return all(x == y for i, (x, y) in enumerate(zip(a, b, strict=True)) if i not in padding)


@pytest.mark.parametrize("frame_id", ["imu_link", "r1/imu_link", "x"])
def test_cdr_matches_rclpy(frame_id: str) -> None:
    rng = np.random.default_rng(3)
    t_ns = np.array([1_700_000_000_123_456_789, 5])
    acc, rate = rng.normal(size=(2, 3)), rng.normal(size=(2, 3))
    for i, data in enumerate(encode_imu(t_ns, acc, rate, frame_id, 0.0025, 2.5e-5)):
        m = deserialize_message(data, Imu)
        assert m.header.frame_id == frame_id
        assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == t_ns[i]
        assert [m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] \
            == acc[i].tolist()
        assert [m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] \
            == rate[i].tolist()
        assert m.orientation_covariance[0] == -1.0
        assert m.linear_acceleration_covariance[4] == 0.0025
        fid_end = 16 + len(frame_id) + 1
        padding = list(range(fid_end, fid_end + (-(fid_end - 4)) % 8))
        assert _same_except_padding(data, serialize_message(m), padding)
    tdata = encode_temperature(t_ns[:1], np.array([31.25]), frame_id, 0.01)[0]
    tm = deserialize_message(tdata, Temperature)
    assert (tm.temperature, tm.variance, tm.header.frame_id) == (31.25, 0.01, frame_id)
    assert encode_string("board: ü") == serialize_message(String(data="board: ü"))


def test_bag_round_trip_and_namespace(tmp_path: Path) -> None:
    rec = simulate("static_tilted", 3.0, 100.0, seed=2)
    bag = write_bag(tmp_path / "ns.mcap", rec, namespace="/robot1")
    r = load_recording(bag)
    assert r.imu_topic == "/robot1/imu/data_raw"
    ref = to_recording(rec)
    np.testing.assert_array_equal(r.accel_b_m_s2, ref.accel_b_m_s2)
    np.testing.assert_array_equal(r.rate_b_rad_s, ref.rate_b_rad_s)
    np.testing.assert_allclose(r.t_s, ref.t_s, atol=1e-9)
    np.testing.assert_array_equal(r.temp_c, ref.temp_c)
    assert r.board_text == rec.board_text and "sensors:" in (r.board_text or "")
    assert r.rate_hz == pytest.approx(100.0)
    # the same topic named explicitly, with or without the leading slash
    assert load_recording(bag, "robot1/imu/data_raw").imu_topic == "/robot1/imu/data_raw"


def test_topic_errors(tmp_path: Path) -> None:
    rec = simulate("static_level", 1.0, 50.0, seed=0)
    bag = write_bag(tmp_path / "a.mcap", rec)
    with pytest.raises(CalibError, match="not sensor_msgs/msg/Imu"):
        load_recording(bag, "/imu/temperature")
    with pytest.raises(CalibError, match="no topic '/nope'"):
        load_recording(bag, "/nope")
    two = tmp_path / "two.mcap"
    with BagWriter(two) as w:
        for t in ("/a/imu/data_raw", "/b/imu/data_raw"):
            w.add_channel(t, "sensor_msgs/msg/Imu", [OfferedQos()])
            w.write(t, encode_imu(np.array([1]), np.zeros((1, 3)), np.zeros((1, 3)))[0], 1)
    with pytest.raises(CalibError, match="several imu/data_raw topics"):
        load_recording(two)
    assert load_recording(two, "/b/imu/data_raw").imu_topic == "/b/imu/data_raw"


def test_ins_simulate_command(tmp_path: Path) -> None:
    out = tmp_path / "s.mcap"
    code, stdout, _ = run_ins(["simulate", "static_level", "-o", str(out), "--duration", "2",
                               "--rate", "50", "--seed", "4"])
    assert code == 0 and "100 samples" in stdout
    assert len(load_recording(out).t_s) == 100
    code, _, err = run_ins(["simulate", "static_level", "-o", str(tmp_path / "x" / "s.mcap")])
    assert code != 0 and err.count("\n") == 1 and "does not exist" in err


def test_tumble_poses_put_every_axis_up_and_down() -> None:
    traj = make_trajectory("tumble")
    hold, move, rest = 10.0, 4.0, 10.0
    t_mid = np.array([rest / 2] + [rest + k * (move + hold) + move + hold / 2
                                   for k in range(len(TUMBLE_POSES_DEG) - 1)])
    s = traj.sample(t_mid)
    np.testing.assert_allclose(np.linalg.norm(s.specific_force_b_m_s2, axis=1), G, atol=1e-9)
    assert np.abs(s.rate_b_rad_s).max() == 0.0  # still in every pose
    f = s.specific_force_b_m_s2
    for k in range(3):  # each axis sees +g and -g
        assert f[:, k].max() == pytest.approx(G) and f[:, k].min() == pytest.approx(-G)
    assert traj.duration_s == rest + (len(TUMBLE_POSES_DEG) - 1) * (move + hold) + hold


def test_rate_table_spins_whole_turns_about_one_axis_at_a_time() -> None:
    traj = make_trajectory("rate_table")
    t = np.arange(0.0, traj.duration_s, 1e-3)
    s = traj.sample(t)
    w = s.rate_b_rad_s
    # one axis at a time, and the plateaus reach the plan's rates
    assert np.all(np.sum(np.abs(w) > 1e-12, axis=1) <= 1)
    assert np.degrees(np.abs(w).max(axis=0)) == pytest.approx([60.0, 60.0, 60.0])
    # every spin is a whole turn: the angle integrates back to zero after each ± pair
    ang = np.degrees(np.cumsum(w, axis=0) * 1e-3)
    assert np.abs(ang[-1]).max() < 1e-6
    assert np.abs(ang).max() == pytest.approx(360.0, abs=0.1)
    np.testing.assert_allclose(s.specific_force_b_m_s2[-1], [0.0, 0.0, G], atol=1e-9)


def test_two_clocks_in_one_topic_are_refused(tmp_path: Path) -> None:
    a = simulate("static_level", 2.0, 50.0, seed=1)
    b = simulate("static_level", 2.0, 50.0, seed=2)
    bag = tmp_path / "two_clocks.mcap"
    with BagWriter(bag) as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
        ia = encode_imu(a.t_ns, a.accel_b_m_s2, a.rate_b_rad_s)
        ib = encode_imu(b.t_ns - 1_000_000_000_000_000, b.accel_b_m_s2, b.rate_b_rad_s)
        for k, (da, db) in enumerate(zip(ia, ib, strict=True)):  # interleaved, as received
            w.write("/imu/data_raw", da, int(a.t_ns[k]))
            w.write("/imu/data_raw", db, int(a.t_ns[k]))
    code, _, err = run_ins(["calibrate", "gyro", str(bag)])
    assert code != 0 and err.count("\n") == 1 and "two publishers" in err, err
