"""The cockpit's HTTP and WebSocket server (aiohttp), on its own thread and asyncio loop.

Routes: ``/`` the page (``web/index.html`` with ``cockpit.js`` and ``cockpit.css`` beside it;
nothing from elsewhere, so it works offline), ``GET /api/state`` the current values as JSON
(keys in INTERFACE.md, Cockpit), ``/ws`` the live updates (one JSON frame per tick with what
changed, :meth:`ins_cockpit.state.CockpitState.frame`), ``POST /api/call/{service}`` the
strapdown node's services (``initialize``, ``reset``, ``set_righting`` with ``{"data": bool}``).

The rclpy side never waits for this thread: it writes into the shared state and calls
:meth:`CockpitServer.tick` (thread-safe, returns at once) after each of its timer ticks; service
calls go the other way through a callable that returns a ``concurrent.futures.Future``.

Security:

- Loopback by default; :func:`check_bind` refuses another address unless remote access was
  asked for, and then every request needs the access token (query ``token=``, header
  ``X-Cockpit-Token`` or the cookie the page gets when it is opened with the token), compared
  in constant time.
- On loopback the ``Host`` header must name a loopback host (a DNS-rebinding page cannot talk
  to the cockpit), and a WebSocket or a POST from another origin is refused (``Origin``).
- POSTs need ``Content-Type: application/json`` (a cross-site form cannot send one without a
  CORS pre-flight, which is never answered).
- Service calls are rate-limited per service (``min_interval_s``, one in flight).
- The page writes every string from a topic with ``textContent`` (never as HTML), and the
  Content-Security-Policy allows scripts from this server only: a ``<script>`` in a diagnostic
  message shows as text and cannot run.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import hmac
import ipaddress
import json
import secrets
import threading
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from ins_cockpit.state import CockpitState
from ins_common.errors import ConfigError

__all__ = ["SERVICES", "CockpitServer", "ServerOptions", "check_bind", "is_loopback"]

WEB_DIR = Path(__file__).resolve().parent / "web"

#: Page name of a service -> the strapdown node's service (INTERFACE.md, Services).
SERVICES = {"initialize": "ins/initialize", "reset": "ins/reset",
            "set_righting": "ins/set_righting"}

#: ``call(service, data) -> Future[(success, message)]``, data is the SetBool value or None.
ServiceCaller = Callable[[str, bool | None], "concurrent.futures.Future[tuple[bool, str]]"]

_CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'")
_COOKIE = "ins_cockpit_token"
_STATIC = {"/": ("index.html", "text/html"), "/cockpit.js": ("cockpit.js", "text/javascript"),
           "/cockpit.css": ("cockpit.css", "text/css")}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bind(host: str, allow_remote: bool) -> None:
    """Refuse an address other than loopback unless remote access was asked for."""
    if not is_loopback(host) and not allow_remote:
        raise ConfigError(f"--host {host} is not a loopback address: the cockpit controls the "
                          "navigation; add --allow-remote to serve it there (a token is then "
                          "required)")


@dataclass
class ServerOptions:
    host: str = "127.0.0.1"
    port: int = 8080
    allow_remote: bool = False
    service_timeout_s: float = 30.0
    min_interval_s: float = 1.0


class _RateLimit:
    """Per service: at most one call in flight and calls at least ``min_interval_s`` apart."""

    def __init__(self, min_interval_s: float) -> None:
        self.min_interval_s = min_interval_s
        self._last: dict[str, float] = {}
        self._busy: set[str] = set()
        self.refused = 0

    def acquire(self, key: str) -> str | None:
        """None when the call may go ahead, else why not."""
        now = time.monotonic()
        if key in self._busy:
            self.refused += 1
            return f"a call of {SERVICES[key]} is still waiting for its answer"
        wait = self._last.get(key, -1e9) + self.min_interval_s - now
        if wait > 0:
            self.refused += 1
            return f"too many calls of {SERVICES[key]}: try again in {wait:.1f} s"
        self._last[key] = now
        self._busy.add(key)
        return None

    def release(self, key: str) -> None:
        self._busy.discard(key)


class CockpitServer:
    """Serves the page for ``state``; :meth:`start` runs it on a thread of its own."""

    def __init__(self, state: CockpitState, call: ServiceCaller, opts: ServerOptions) -> None:
        check_bind(opts.host, opts.allow_remote)
        self.state = state
        self.opts = opts
        self._call = call
        self.token: str | None = secrets.token_urlsafe(24) if opts.allow_remote else None
        self._limit = _RateLimit(opts.min_interval_s)
        self._clients: dict[web.WebSocketResponse, dict[str, int]] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread: threading.Thread | None = None
        self._started = threading.Event()
        self._wake: asyncio.Event | None = None
        self._error: BaseException | None = None
        self.frames_sent = 0
        self.connections = 0
        self.service_calls = 0
        self.port = opts.port

    # ------------------------------------------------------------------ lifecycle
    def start(self, timeout_s: float = 10.0) -> None:
        """Bind and serve on a new thread; raises ConfigError when the port cannot be bound."""
        self._thread = threading.Thread(target=self._run, name="cockpit-web", daemon=True)
        self._thread.start()
        if not self._started.wait(timeout_s):
            raise ConfigError("the cockpit's web server did not start")
        if self._error is not None:
            raise ConfigError(f"cannot serve on {self.opts.host}:{self.opts.port}: "
                              f"{self._error}") from None

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            loop.run_until_complete(self._serve())
        except OSError as exc:
            self._error = OSError(exc.strerror or str(exc))
        except BaseException as exc:  # reported by start()
            self._error = exc
        finally:
            self._started.set()
            if self._runner is not None:
                with contextlib.suppress(Exception):
                    loop.run_until_complete(self._runner.cleanup())
            loop.close()

    async def _serve(self) -> None:
        app = web.Application(middlewares=[self._guard])
        app.router.add_get("/", self._static)
        app.router.add_get("/cockpit.js", self._static)
        app.router.add_get("/cockpit.css", self._static)
        app.router.add_get("/api/state", self._api_state)
        app.router.add_post("/api/call/{service}", self._api_call)
        app.router.add_get("/ws", self._ws)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.opts.host, self.opts.port, reuse_address=True)
        await site.start()
        server = getattr(site, "_server", None)
        if self.opts.port == 0 and server is not None and server.sockets:
            self.port = int(server.sockets[0].getsockname()[1])
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()
        self._started.set()
        pusher = asyncio.ensure_future(self._push_loop())
        await self._stop.wait()
        pusher.cancel()
        for ws in list(self._clients):
            with contextlib.suppress(Exception):
                await ws.close()

    def stop(self) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def tick(self) -> None:
        """New values are in the state: push them to the clients (any thread, returns at once)."""
        loop, wake = self._loop, self._wake
        if loop is not None and wake is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(wake.set)

    @property
    def url(self) -> str:
        host = self.opts.host if ":" not in self.opts.host else f"[{self.opts.host}]"
        base = f"http://{host}:{self.port}/"
        return base + (f"?token={self.token}" if self.token else "")

    @property
    def clients(self) -> int:
        return len(self._clients)

    def status(self) -> dict[str, object]:
        """Figures for /diagnostics and the final line."""
        return {"url": self.url.split("?")[0], "clients": len(self._clients),
                "frames_sent": self.frames_sent, "connections": self.connections,
                "service_calls": self.service_calls,
                "service_calls_refused": self._limit.refused}

    # ------------------------------------------------------------------ security
    def _authorised(self, request: web.Request) -> bool:
        if self.token is None:
            return True
        given = (request.query.get("token") or request.headers.get("X-Cockpit-Token")
                 or request.cookies.get(_COOKIE) or "")
        return hmac.compare_digest(given.encode(), self.token.encode())

    def _refusal(self, request: web.Request) -> str | None:
        if not self._authorised(request):
            return "an access token is required (open the URL that ins cockpit printed)"
        host = (request.host or "").rsplit(":", 1)[0] if request.host else ""
        if not self.opts.allow_remote and not is_loopback(host):
            return f"Host {host!r} is not a loopback name"
        origin = request.headers.get("Origin")
        unsafe = request.method == "POST" or request.path == "/ws"
        if unsafe and origin is not None and origin != f"{request.scheme}://{request.host}":
            return f"requests from origin {origin!r} are refused"
        return None

    @web.middleware
    async def _guard(self, request: web.Request,
                     handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
                     ) -> web.StreamResponse:
        why = self._refusal(request)
        if why is not None:
            resp: web.StreamResponse = web.json_response({"error": why}, status=403)
        else:
            resp = await handler(request)
        resp.headers["Content-Security-Policy"] = _CSP
        resp.headers["X-Content-Type-Options"] = "nosniff"
        resp.headers["Referrer-Policy"] = "no-referrer"
        resp.headers["Cache-Control"] = "no-store"
        return resp

    # ------------------------------------------------------------------ handlers
    async def _static(self, request: web.Request) -> web.Response:
        name, ctype = _STATIC[request.path]
        body = (WEB_DIR / name).read_bytes()
        resp = web.Response(body=body, content_type=ctype, charset="utf-8")
        if self.token is not None and request.query.get("token"):
            resp.set_cookie(_COOKIE, self.token, httponly=True, samesite="Strict")
        return resp

    async def _api_state(self, request: web.Request) -> web.Response:
        body = self.state.api_state()
        body["clients"] = len(self._clients)
        body["service_calls_refused"] = self._limit.refused
        return web.json_response(body, dumps=_dumps)

    async def _api_call(self, request: web.Request) -> web.Response:
        key = request.match_info["service"]
        if key not in SERVICES:
            return web.json_response({"success": False, "message": f"no service {key!r}"},
                                     status=404)
        if request.content_type != "application/json":
            return web.json_response({"success": False,
                                      "message": "Content-Type must be application/json"},
                                     status=415)
        try:
            body = await request.json()
        except (ValueError, UnicodeDecodeError):
            body = None
        data: bool | None = None
        if key == "set_righting":
            if not isinstance(body, dict) or not isinstance(body.get("data"), bool):
                return web.json_response({"success": False,
                                          "message": 'set_righting needs {"data": true|false}'},
                                         status=400)
            data = body["data"]
        why = self._limit.acquire(key)
        if why is not None:
            return web.json_response({"service": SERVICES[key], "success": False,
                                      "message": why}, status=429)
        t0 = time.monotonic()
        self.service_calls += 1
        try:
            fut = self._call(key, data)
            ok, message = await asyncio.wait_for(asyncio.wrap_future(fut),
                                                 self.opts.service_timeout_s)
        except TimeoutError:
            ok, message = False, (f"no answer from {SERVICES[key]} within "
                                  f"{self.opts.service_timeout_s:g} s")
        finally:
            self._limit.release(key)
        return web.json_response({"service": SERVICES[key], "success": ok, "message": message,
                                  "duration_s": round(time.monotonic() - t0, 3)})

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        sent: dict[str, int] = {}
        first = self.state.frame(sent) or {}
        first["hello"] = {"server_time": time.time()}
        await ws.send_str(_dumps(first))
        self._clients[ws] = sent
        self.connections += 1
        try:
            async for msg in ws:  # the page sends nothing that matters; keep reading
                if msg.type in (WSMsgType.ERROR, WSMsgType.CLOSE):
                    break
        finally:
            self._clients.pop(ws, None)
        return ws

    async def _push_loop(self) -> None:
        assert self._wake is not None
        while True:
            await self._wake.wait()
            self._wake.clear()
            now = time.time()
            for ws, sent in list(self._clients.items()):
                frame = self.state.frame(sent)
                if frame is None or ws.closed:
                    continue
                frame["server_time"] = now
                try:
                    await ws.send_str(_dumps(frame))
                    self.frames_sent += 1
                except (ConnectionError, RuntimeError):
                    self._clients.pop(ws, None)


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)
