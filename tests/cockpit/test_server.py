"""The cockpit's web server without ROS: loopback only unless asked, the token, Host and Origin
checks, the rate limit of service calls, the WebSocket frames, the security headers."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import math
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import aiohttp
import pytest

from ins_cockpit.server import CockpitServer, ServerOptions, check_bind
from ins_cockpit.state import CockpitState
from ins_common.errors import ConfigError


class FakeCalls:
    def __init__(self) -> None:
        self.calls: list[tuple[str, bool | None]] = []

    def __call__(self, key: str, data: bool | None) -> concurrent.futures.Future[tuple[bool, str]]:
        self.calls.append((key, data))
        fut: concurrent.futures.Future[tuple[bool, str]] = concurrent.futures.Future()
        fut.set_result((True, f"{key} done ({data})"))
        return fut


@pytest.fixture
def served(request: pytest.FixtureRequest) -> Iterator[tuple[CockpitServer, FakeCalls]]:
    remote = getattr(request, "param", False)
    calls = FakeCalls()
    st = CockpitState()
    st.set_attitude(1.0, math.radians(20.0), 0.0, math.radians(30.0))
    server = CockpitServer(st, calls, ServerOptions(port=0, allow_remote=remote,
                                                    min_interval_s=5.0))
    server.start()
    try:
        yield server, calls
    finally:
        server.stop()


def _get(url: str, headers: dict[str, str] | None = None,
         data: bytes | None = None) -> tuple[int, dict[str, str], Any]:
    req = urllib.request.Request(url, headers=headers or {}, data=data,
                                 method="POST" if data is not None else "GET")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            body = r.read()
            return r.status, dict(r.headers), body
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def test_a_non_loopback_host_is_refused_without_allow_remote() -> None:
    for host in ("0.0.0.0", "192.0.2.1", "example.org"):
        with pytest.raises(ConfigError, match="--allow-remote"):
            check_bind(host, allow_remote=False)
        check_bind(host, allow_remote=True)
    for host in ("127.0.0.1", "127.0.0.2", "::1", "localhost"):
        check_bind(host, allow_remote=False)


def test_page_and_state_with_security_headers(served: tuple[CockpitServer, FakeCalls]) -> None:
    server, _ = served
    base = f"http://127.0.0.1:{server.port}"
    code, headers, body = _get(base + "/")
    assert code == 200 and b"cockpit.js" in body
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    assert headers["X-Content-Type-Options"] == "nosniff"
    for asset in ("/cockpit.js", "/cockpit.css"):
        assert _get(base + asset)[0] == 200
    code, _, body = _get(base + "/api/state")
    state = json.loads(body)
    assert code == 200 and state["bank_deg"] == 20.0 and state["heading_deg"] == 30.0
    # a DNS-rebinding page: the Host is not a loopback name
    code, _, body = _get(base + "/api/state", {"Host": "attacker.example:8080"})
    assert code == 403 and b"loopback" in body


def test_service_calls_need_json_are_rate_limited_and_refuse_other_origins(
        served: tuple[CockpitServer, FakeCalls]) -> None:
    server, calls = served
    url = f"http://127.0.0.1:{server.port}/api/call/"
    js = {"Content-Type": "application/json"}
    code, _, body = _get(url + "initialize", js, b"{}")
    assert code == 200 and json.loads(body)["success"] and calls.calls == [("initialize", None)]
    code, _, body = _get(url + "initialize", js, b"{}")  # again at once: refused
    assert code == 429 and "try again" in json.loads(body)["message"]
    assert _get(url + "reset", {"Content-Type": "text/plain"}, b"x")[0] == 415  # form-like
    assert _get(url + "reset", {**js, "Origin": "http://evil.example"}, b"{}")[0] == 403
    assert _get(url + "set_righting", js, b'{"data": "yes"}')[0] == 400
    code, _, body = _get(url + "set_righting", js, b'{"data": false}')
    assert code == 200 and calls.calls[-1] == ("set_righting", False)
    assert _get(url + "shutdown", js, b"{}")[0] == 404
    assert len(calls.calls) == 2


@pytest.mark.parametrize("served", [True], indirect=True)
def test_remote_access_needs_the_token_everywhere(served: tuple[CockpitServer, FakeCalls]) -> None:
    server, calls = served
    assert server.token and len(server.token) >= 24 and server.token in server.url
    base = f"http://127.0.0.1:{server.port}"
    for path in ("/", "/cockpit.js", "/api/state"):
        assert _get(base + path)[0] == 403
        assert _get(base + path + "?token=wrong")[0] == 403
        assert _get(base + path + f"?token={server.token}")[0] == 200
    assert _get(base + "/api/state", {"X-Cockpit-Token": server.token})[0] == 200
    code, _, _ = _get(base + "/api/call/reset", {"Content-Type": "application/json"}, b"{}")
    assert code == 403 and calls.calls == []

    async def ws(url: str) -> dict[str, Any]:
        async with aiohttp.ClientSession() as s, s.ws_connect(url) as w:
            msg = await w.receive(timeout=5)
            return json.loads(msg.data)

    with pytest.raises(aiohttp.WSServerHandshakeError):
        asyncio.run(ws(f"ws://127.0.0.1:{server.port}/ws"))
    first = asyncio.run(ws(f"ws://127.0.0.1:{server.port}/ws?token={server.token}"))
    assert first["nav"]["bank_deg"] == 20.0


def test_websocket_sends_changes_after_each_tick(served: tuple[CockpitServer, FakeCalls]) -> None:
    server, _ = served

    async def run() -> list[dict[str, Any]]:
        frames = []
        async with aiohttp.ClientSession() as s, \
                s.ws_connect(f"ws://127.0.0.1:{server.port}/ws") as w:
            frames.append(json.loads((await w.receive(timeout=5)).data))
            for i in range(3):
                server.state.set_attitude(2.0 + i, 0.0, 0.0, math.radians(10.0 * i))
                server.tick()
                frames.append(json.loads((await w.receive(timeout=5)).data))
        return frames

    frames = asyncio.run(run())
    assert "hello" in frames[0]
    assert [f["nav"]["heading_deg"] for f in frames[1:]] == [0.0, 10.0, 20.0]
    assert all(set(f) == {"nav", "server_time"} for f in frames[1:])
