"""The viewer's HTTP server (standard library only), run in its own threads.

Routes (loopback only):

* ``GET /`` — the page; ``GET /stream.mjpg`` — the live pictures as MJPEG
  (``multipart/x-mixed-replace``; each part has ``X-Stamp-Ns``, the state it shows);
* ``GET /events`` — server-sent events: ``state`` (the newest /avatar/state as JSON)
  and ``latency`` (new planning calls); ``GET /frame.jpg`` — the newest picture;
  ``GET /status`` — JSON for tools: the newest state, counters, client count;
* ``POST /cmd`` — ``{"speed": -1..1, "turn": rad/s}`` as ``application/json``.

Every client gets the newest value each time it is ready for one (see
:mod:`ctroad.viewer.slots`), so a slow client drops frames and nobody else notices.
Anything malformed gets a 4xx with a one-line reason, and the server keeps serving.
"""
from __future__ import annotations

import json
import math
import socket
import threading
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable

from ctroad.viewer.page import PAGE
from ctroad.viewer.slots import CommandSlot, Counter, LatestSlot, Ring

MAX_BODY = 4096          # a command is a few dozen bytes
MAX_STREAMS = 16         # each stream holds a thread; a bound keeps a runaway tab harmless
MAX_TURN = 3.0           # rad/s; the teleop uses 0.8
STREAM_SNDBUF = 64 * 1024
WAIT_S = 1.0             # a stream re-checks for shutdown at least this often


@dataclass
class Hub:
    """What the node's thread hands to the server's threads (all thread-safe)."""

    frames: LatestSlot = field(default_factory=LatestSlot)   # (stamp_ns, jpeg bytes)
    states: LatestSlot = field(default_factory=LatestSlot)   # dict, JSON-ready
    latency: Ring = field(default_factory=lambda: Ring(240))  # dicts, one per planning call
    command: CommandSlot = field(default_factory=CommandSlot)
    counts: Counter = field(default_factory=Counter)
    info: dict = field(default_factory=dict)                 # scene name, queue size (set once)
    streams: int = 0
    sent_seq: dict = field(default_factory=dict)              # MJPEG stream id -> last frame seq it sent
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def close(self) -> None:
        self.frames.close()
        self.states.close()

    def enter_stream(self) -> bool:
        with self._lock:
            if self.streams >= MAX_STREAMS:
                return False
            self.streams += 1
            return True

    def leave_stream(self) -> None:
        with self._lock:
            self.streams -= 1

    def track(self, key: int, seq: int | None) -> None:
        """Record the last frame a stream sent (None: the stream ended)."""
        with self._lock:
            if seq is None:
                self.sent_seq.pop(key, None)
            else:
                self.sent_seq[key] = seq

    def lags(self) -> list[int]:
        """For each open MJPEG stream, how many frames behind the newest it is."""
        newest = self.frames.latest()[0]
        with self._lock:
            return sorted(newest - s for s in self.sent_seq.values())


class BadRequest(Exception):
    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code, self.reason = code, reason


def parse_command(body: bytes) -> tuple[float, float]:
    """(speed, turn) from a /cmd body, or BadRequest(400) saying what is wrong."""
    try:
        doc = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadRequest(400, f"body is not JSON: {exc}") from None
    if not isinstance(doc, dict) or set(doc) - {"speed", "turn"} or "speed" not in doc:
        raise BadRequest(400, 'expected {"speed": -1..1, "turn": rad/s (optional)}')
    speed, turn = doc["speed"], doc.get("turn", 0.0)
    for name, v, lim in (("speed", speed, 1.0), ("turn", turn, MAX_TURN)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > lim:
            raise BadRequest(400, f"{name} must be a number in [-{lim:g}, {lim:g}], got {v!r}")
    return float(speed), float(turn)


class Handler(BaseHTTPRequestHandler):
    server: "ViewerServer"
    protocol_version = "HTTP/1.1"
    timeout = 10  # a client that stalls mid-request (or mid-send) is dropped, not waited for
    error_content_type = "text/plain; charset=utf-8"
    error_message_format = "%(code)d %(message)s: %(explain)s\n"
    server_version = "ctroad-viewer/1"
    # A bare "GARBAGE" line would count as HTTP/0.9, whose answers carry no status line.
    default_request_version = "HTTP/1.0"

    # -- plumbing ----------------------------------------------------------------------
    def log_message(self, fmt: str, *args) -> None:  # one line per request would flood the log
        pass

    def log_error(self, fmt: str, *args) -> None:
        self.server.hub.counts.add("errors")

    def _reply(self, code: int, body: bytes, ctype: str, extra: dict | None = None) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _fail(self, code: int, reason: str, extra: dict | None = None) -> None:
        self.server.hub.counts.add(f"http_{code}")
        self._reply(code, json.dumps({"error": reason}).encode() + b"\n", "application/json", extra)

    def _host_ok(self) -> bool:
        # Loopback only, and only under a loopback name: a web page elsewhere that
        # resolves its own name to 127.0.0.1 (DNS rebinding) must not drive the avatar.
        host = self.headers.get("Host")
        if host is None:
            return self.request_version == "HTTP/1.0"
        name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
        return name in ("127.0.0.1", "localhost", "[::1]")

    def _route(self, method: str) -> None:
        path = self.path.split("?", 1)[0]
        routes = GET_ROUTES if method in ("GET", "HEAD") else POST_ROUTES
        if not self._host_ok():
            return self._fail(403, f"Host {self.headers.get('Host')!r} is not a loopback name")
        fn = routes.get(path)
        if fn is None:
            other = POST_ROUTES if routes is GET_ROUTES else GET_ROUTES
            if path in other:
                allow = "POST" if other is POST_ROUTES else "GET, HEAD"
                return self._fail(405, f"{method} not allowed on {path}", {"Allow": allow})
            return self._fail(404, f"no such page: {path}")
        try:
            fn(self)
        except BadRequest as exc:
            self._fail(exc.code, exc.reason)
        except (BrokenPipeError, ConnectionResetError, socket.timeout):
            self.close_connection = True  # the client went away: nothing to answer

    def do_GET(self) -> None:
        self._route("GET")

    def do_HEAD(self) -> None:
        self._route("HEAD")

    def do_POST(self) -> None:
        self._route("POST")

    def _not_allowed(self) -> None:
        self._fail(405, f"{self.command} is not supported here", {"Allow": "GET, HEAD, POST"})

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _not_allowed

    # -- routes ------------------------------------------------------------------------
    def page(self) -> None:
        self._reply(200, PAGE.encode(), "text/html; charset=utf-8")

    def frame(self) -> None:
        _seq, f = self.server.hub.frames.latest()
        if f is None:
            return self._fail(503, "no picture yet: the renderer has not drawn one")
        self._reply(200, f[1], "image/jpeg", {"X-Stamp-Ns": str(f[0])})

    def status(self) -> None:
        hub = self.server.hub
        _s, state = hub.states.latest()
        body = {"state": state, "info": hub.info, "streams": hub.streams, "counts": hub.counts.snapshot(),
                "frames_seq": hub.frames.latest()[0], "latency_calls": hub.latency.total,
                "stream_lags": hub.lags()}
        self._reply(200, json.dumps(body).encode(), "application/json")

    def cmd(self) -> None:
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":  # also makes a cross-site form post need a preflight we refuse
            raise BadRequest(415, f"Content-Type must be application/json, got {ctype or 'none'!r}")
        length = self.headers.get("Content-Length")
        if length is None or not length.isdigit():
            raise BadRequest(411, "Content-Length is required")
        if int(length) > MAX_BODY:
            self.close_connection = True  # do not read the oversized body
            raise BadRequest(413, f"body over {MAX_BODY} bytes")
        speed, turn = parse_command(self.rfile.read(int(length)))
        self.server.hub.command.set(speed, turn)
        self.send_response(204)
        self.send_header("Content-Length", "0")
        self.end_headers()

    def _stream(self, ctype: str, loop: Callable[[], None]) -> None:
        hub = self.server.hub
        if not hub.enter_stream():
            return self._fail(503, f"too many open streams (at most {MAX_STREAMS})")
        try:
            # A small kernel buffer: a slow client then blocks its own thread (and skips
            # to the newest frame) within a frame or two, instead of being fed megabytes
            # of stale pictures that it would show seconds late.
            self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, STREAM_SNDBUF)
            self.close_connection = True  # a stream ends only when the connection does
            self.send_response(200)
            self.send_header("Content-Type", ctype)
            self.send_header("Cache-Control", "no-store")
            self.send_header("Connection", "close")
            self.end_headers()
            if self.command != "HEAD":
                loop()
        finally:
            hub.leave_stream()

    def mjpeg(self) -> None:
        def loop() -> None:
            hub, key = self.server.hub, id(self)
            seq = max(hub.frames.latest()[0] - 1, 0)  # start with the newest picture (or the first)
            hub.track(key, seq)
            try:
                while not self.server.stopping:
                    got = hub.frames.wait_newer(seq, WAIT_S)
                    if got is None:
                        continue
                    if seq > 0:
                        hub.counts.add("frames_dropped", got[0] - seq - 1)  # skipped while this client wrote
                    seq, (stamp, jpeg) = got[0], got[1]
                    self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n"
                                     b"X-Stamp-Ns: %d\r\n\r\n" % (len(jpeg), stamp) + jpeg + b"\r\n")
                    self.wfile.flush()
                    hub.track(key, seq)
                    hub.counts.add("frames_sent")
            finally:
                hub.track(key, None)
        self._stream("multipart/x-mixed-replace; boundary=frame", loop)

    def events(self) -> None:
        def loop() -> None:
            hub, seq, calls = self.server.hub, 0, 0
            self.wfile.write(b"event: info\ndata: %s\n\n" % json.dumps(hub.info).encode())
            while not self.server.stopping:
                got = hub.states.wait_newer(seq, WAIT_S)
                out = b""
                if got is not None:
                    seq = got[0]
                    out += b"event: state\ndata: %s\n\n" % json.dumps(got[1]).encode()
                total = hub.latency.total
                if total > calls:
                    new = hub.latency.items()[-(total - calls):]
                    calls = total
                    out += b"event: latency\ndata: %s\n\n" % json.dumps(new).encode()
                self.wfile.write(out or b": idle\n\n")  # a comment line finds a closed client
                self.wfile.flush()
        self._stream("text/event-stream", loop)


GET_ROUTES = {"/": Handler.page, "/index.html": Handler.page, "/stream.mjpg": Handler.mjpeg,
              "/events": Handler.events, "/frame.jpg": Handler.frame, "/status": Handler.status}
POST_ROUTES = {"/cmd": Handler.cmd}


class ViewerServer(ThreadingHTTPServer):
    """A threading HTTP server bound to loopback, serving `hub`; one thread per client."""

    daemon_threads = True       # open streams never keep the process alive
    block_on_close = False
    allow_reuse_address = True

    def __init__(self, hub: Hub, port: int, host: str = "127.0.0.1") -> None:
        self.hub = hub
        self.stopping = False
        super().__init__((host, port), Handler)
        self.thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def start(self) -> "ViewerServer":
        self.thread = threading.Thread(target=self.serve_forever, kwargs={"poll_interval": 0.2},
                                       name="viewer-http", daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self.stopping = True
        self.hub.close()  # wakes every stream so its thread ends
        self.shutdown()
        self.server_close()
