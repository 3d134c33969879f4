"""The cockpit page in a real browser (Debian's chromium, headless, driven by Playwright) against
``ins cockpit`` as a process and a stand-in graph in this process: the page loads without
console errors, the horizon and the compass show the published bank and heading, a diagnostic
message with ``<script>`` shows as text and runs nothing, Initialise calls ``ins/initialize``
and shows its answer (Righting and Reset their services), and the page reconnects after the
cockpit restarts."""

from __future__ import annotations

import json
import re
import time
import urllib.request
from collections.abc import Callable
from typing import Any

import pytest
from cockpit_fixtures import Cockpit, FakeGraph, wait_js

pytestmark = pytest.mark.integration

CONTRACT_KEYS = {"bank_deg", "pitch_deg", "heading_deg", "east_m", "north_m", "up_m",
                 "speed_m_s", "stamp", "gps", "temperature_c", "nav_state"}


def _rotation(page: Any, element_id: str) -> float:
    transform = page.get_attribute(f"#{element_id}", "transform") or ""
    m = re.search(r"rotate\(([-\d.]+)", transform)
    assert m, transform
    return float(m.group(1))


def test_page_shows_the_graph_and_calls_the_services(
        browser: Any, cockpit: Cockpit, fake_graph: FakeGraph,
        console_errors: Callable[[Any], list[str]]) -> None:
    fake_graph.bank_deg, fake_graph.pitch_deg, fake_graph.heading_deg = 20.0, 5.0, 30.0
    fake_graph.diag_message = ('<script>window.__pwned = 1</script>'
                               '<img src=x onerror="window.__pwned = 2">')
    fake_graph.attitude_on = False  # first ins/odom alone: no angles yet, the page still draws
    url = cockpit.start()
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors = console_errors(page)
    page.goto(url)
    wait_js(page, "window.cockpit && window.cockpit.connected")
    wait_js(page, "document.getElementById('east').textContent === '3.00 m'", timeout_s=40)
    assert page.text_content("#bank") == "–"
    assert errors == [] and page.evaluate("window.cockpit.errors") == [], errors
    fake_graph.attitude_on = True
    # the horizon and the compass show what was published (the page's state and its SVG)
    wait_js(page, "window.cockpit.shown.bank_deg !== null && "
                  "Math.abs(window.cockpit.shown.bank_deg - 20) < 1e-6 && "
                  "Math.abs(window.cockpit.shown.heading_deg - 30) < 1e-6", timeout_s=40)
    shown = page.evaluate("window.cockpit.shown")
    assert shown["pitch_deg"] == pytest.approx(5.0)
    assert _rotation(page, "horizon") == pytest.approx(-20.0)  # bank right: horizon turns left
    assert _rotation(page, "compass-card") == pytest.approx(30.0)
    # the readouts (drawn on the next animation frame)
    wait_js(page, "document.getElementById('bank').textContent === '+20.0°' && "
                  "document.getElementById('heading').textContent === '+30.0°' && "
                  "document.getElementById('bearing').textContent === '330°'")  # bearing −γ
    # GET /api/state has the contract's keys with the same values
    deadline = time.monotonic() + 30
    while True:  # until the diagnostics (2 Hz) are in too
        with urllib.request.urlopen(url + "api/state", timeout=10) as r:
            state = json.loads(r.read())
        if state["gps"]["satellites"] is not None or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    assert set(state) >= CONTRACT_KEYS
    assert state["bank_deg"] == pytest.approx(20.0) and state["heading_deg"] == pytest.approx(30.0)
    assert state["gps"]["satellites"] == 8 and state["nav_state"] == "navigating"
    # the cockpit reports itself on /diagnostics too (and so lists itself)
    wait_js(page, "window.cockpit.model.diagnostics.some(d => d.name.startsWith('cockpit') && "
                  "Number(d.values.clients) >= 1)")
    # a diagnostic message with markup shows as text and runs nothing
    wait_js(page, "[...document.querySelectorAll('#diag-body .diag-message')]"
                  ".some(e => e.textContent.includes('window.__pwned'))")
    messages = page.eval_on_selector_all("#diag-body .diag-message", "els => els.map(e => "
                                         "e.textContent)")
    assert fake_graph.diag_message in messages
    page.wait_for_timeout(300)  # an injected onerror would have fired by now
    assert page.evaluate("window.__pwned") is None
    assert page.evaluate("document.querySelectorAll('#diag-body script, #diag-body img')"
                         ".length") == 0
    # Initialise calls ins/initialize and shows the answer
    page.click("#btn-initialize")
    wait_js(page, "window.cockpit.lastAnswer !== null")
    assert fake_graph.init_calls == 1
    answer = page.text_content("#answer") or ""
    assert "ins/initialize: success" in answer and "test server: initialised (call 1)" in answer
    assert errors == [], errors  # nothing went wrong on the page so far
    # a second click at once is refused by the rate limit and says so
    page.evaluate("window.cockpit.lastAnswer = null")
    page.click("#btn-initialize")
    wait_js(page, "window.cockpit.lastAnswer !== null")
    assert fake_graph.init_calls == 1 and "try again" in (page.text_content("#answer") or "")
    # Righting (on, from the strapdown node's diagnostics) turns it off; Reset calls ins/reset
    wait_js(page, "document.getElementById('btn-righting').textContent === 'Righting: on'")
    for button, expected in (("#btn-righting", "test server: righting off"),
                             ("#btn-reset", "test server: reset")):
        page.evaluate("window.cockpit.lastAnswer = null")
        page.click(button)
        wait_js(page, "window.cockpit.lastAnswer !== null")
        assert expected in (page.text_content("#answer") or "")
    assert fake_graph.righting_calls == [False] and fake_graph.reset_calls == 1
    # the node restarts: the page reconnects and shows new values
    assert cockpit.stop() == 0
    wait_js(page, "!window.cockpit.connected")
    fake_graph.heading_deg = -45.0
    cockpit.start()
    wait_js(page, "window.cockpit.connected && window.cockpit.connects >= 2 && "
                  "Math.abs(window.cockpit.shown.heading_deg + 45) < 1e-6", timeout_s=30)
    assert _rotation(page, "compass-card") == pytest.approx(-45.0)
    page.close()
    # since then only what the test provoked: the refused call and the connection attempts
    # while the cockpit was down
    assert all("429" in e or "ERR_CONNECTION_REFUSED" in e for e in errors), errors


def test_sim_time_gps_age_and_stamps_follow_the_clock(cockpit: Cockpit, ros: Any) -> None:
    """``ins cockpit --use-sim-time`` beside a graph on /clock (as under ``ins play --clock``):
    the stamp is the bag's and the GPS age is measured on /clock, not on the wall clock."""
    graph = FakeGraph(ros, sim_time_s=1000.0)
    graph.fix_age_s = 3.0
    try:
        url = cockpit.start("--use-sim-time")

        def state() -> dict[str, Any]:
            with urllib.request.urlopen(url + "api/state", timeout=10) as r:
                return dict(json.loads(r.read()))

        deadline = time.monotonic() + 40
        s = state()
        while time.monotonic() < deadline and (s["gps"]["age_s"] is None or s["stamp"] is None):
            time.sleep(0.1)
            s = state()
        assert 1000.0 <= s["stamp"] < 1100.0
        assert 2.0 < s["gps"]["age_s"] < 4.5  # 3 s, plus up to one fix period and a tick
    finally:
        graph.close()
