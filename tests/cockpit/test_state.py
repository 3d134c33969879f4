"""CockpitState: the values the page shows, its frames (only what changed) and the tracks."""

from __future__ import annotations

import math

from ins_cockpit.state import CockpitState, Diagnostic
from ins_sim.geodesy import enu_to_geodetic

CONTRACT_KEYS = {"bank_deg", "pitch_deg", "heading_deg", "east_m", "north_m", "up_m",
                 "speed_m_s", "stamp", "gps", "temperature_c", "nav_state"}


def test_api_state_has_the_contract_keys_in_degrees() -> None:
    st = CockpitState()
    st.set_attitude(12.5, math.radians(20.0), math.radians(-3.0), math.radians(30.0))
    st.set_odom(12.5, 1.0, 2.0, -0.5, 3.0)
    st.set_temperature(24.5)
    st.update_diagnostic(Diagnostic("strapdown_node: navigation", 0, "navigating", "strapdown",
                                    {"phase": "navigating", "righting": "True"}))
    st.update_diagnostic(Diagnostic("gps_node", 0, "fix", "nmea", {"satellites": "9",
                                                                   "hdop": "0.90"}))
    st.set_now(14.0)
    st.add_gps_fix(13.0, 0, 47.0, 8.0, 500.0)
    s = st.api_state()
    assert set(s) >= CONTRACT_KEYS
    assert s["bank_deg"] == 20.0 and s["pitch_deg"] == -3.0 and s["heading_deg"] == 30.0
    assert (s["east_m"], s["north_m"], s["up_m"], s["speed_m_s"]) == (1.0, 2.0, -0.5, 3.0)
    assert s["stamp"] == 12.5 and s["temperature_c"] == 24.5 and s["nav_state"] == "navigating"
    assert s["gps"]["status"] == "FIX" and s["gps"]["satellites"] == 9
    assert s["gps"]["hdop"] == 0.9 and s["gps"]["age_s"] == 1.0
    assert s["righting"] is True


def test_non_finite_values_are_null_and_no_fix_keeps_the_last_fix_age() -> None:
    st = CockpitState()
    st.set_attitude(1.0, math.nan, math.inf, 0.0)
    st.add_gps_fix(1.0, 0, 47.0, 8.0, 500.0)
    st.add_gps_fix(2.0, -1, math.nan, math.nan, math.nan)
    st.set_now(5.0)
    s = st.api_state()
    assert s["bank_deg"] is None and s["pitch_deg"] is None and s["heading_deg"] == 0.0
    assert s["gps"]["status"] == "NO_FIX" and s["gps"]["age_s"] == 4.0


def test_frames_carry_only_what_changed() -> None:
    st = CockpitState()
    sent: dict[str, int] = {}
    first = st.frame(sent)
    assert first is not None and {"nav", "gps", "diagnostics"} <= set(first)
    assert st.frame(sent) is None  # nothing new
    st.set_attitude(1.0, 0.1, 0.0, 0.0)
    f = st.frame(sent)
    assert f is not None and set(f) == {"nav"}
    st.update_diagnostic(Diagnostic("x", 1, "<script>alert(1)</script>", "h", {}))
    f = st.frame(sent)
    assert f is not None and f["diagnostics"][0]["message"] == "<script>alert(1)</script>"


def test_tracks_are_decimated_sent_once_and_start_over_when_time_goes_back() -> None:
    st = CockpitState(track_period_s=0.2, track_max_points=100)
    sent: dict[str, int] = {}
    st.frame(sent)
    for i in range(50):  # 1 s at 50 Hz -> 5 points at 0.2 s spacing
        st.set_odom(i * 0.02, float(i), 0.0, 0.0, 1.0)
    f = st.frame(sent)
    assert f is not None
    pts = f["tracks"]["fused"]
    assert len(pts) == 5 and [p[1] for p in pts] == [0.0, 10.0, 20.0, 30.0, 40.0]
    assert not f["tracks_reset"]
    st.set_odom(1.2, 60.0, 0.0, 0.0, 1.0)
    f = st.frame(sent)
    assert f is not None and [p[1] for p in f["tracks"]["fused"]] == [60.0]
    st.set_odom(0.0, 0.0, 0.0, 0.0, 1.0)  # a looped bag
    f = st.frame(sent)
    assert f is not None and f["tracks_reset"] and len(f["tracks"]["fused"]) == 1


def test_gps_fixes_are_drawn_in_enu_about_the_datum_also_when_it_comes_later() -> None:
    datum = (47.4, 8.5, 500.0)
    lat, lon, alt = enu_to_geodetic([30.0, -40.0, 0.0], datum)
    st = CockpitState()
    st.add_gps_fix(1.0, 0, float(lat), float(lon), float(alt))  # before the datum
    sent: dict[str, int] = {}
    assert "tracks" not in (st.frame(sent) or {})
    st.set_datum(*datum)
    f = st.frame(sent)
    assert f is not None
    (_seq, east, north), = f["tracks"]["gps"]
    assert abs(east - 30.0) < 0.01 and abs(north + 40.0) < 0.01
