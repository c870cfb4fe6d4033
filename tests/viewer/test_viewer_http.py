"""The viewer's server under bad and slow clients: clear errors, and it keeps serving."""
from __future__ import annotations

import json
import socket
import time
import urllib.error
import urllib.request

import pytest

from ctroad.viewer.server import parse_command, BadRequest
from runtime.support import wait_until


def raw(url: str, data: bytes, timeout: float = 10.0) -> bytes:
    """Send `data` as is on a fresh connection; everything the server answers."""
    host, port = url.split("//")[1].strip("/").split(":")
    with socket.create_connection((host, int(port)), timeout=timeout) as s:
        s.sendall(data)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def post(url: str, body: bytes, ctype: str = "application/json") -> tuple[int, bytes]:
    req = urllib.request.Request(url + "cmd", data=body, method="POST", headers={"Content-Type": ctype})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def test_parse_command_names_what_is_wrong():
    assert parse_command(b'{"speed": 1, "turn": -0.8}') == (1.0, -0.8)
    for body, words in ((b"{", "not JSON"), (b'{"speed": 2}', "speed must be"), (b'{"speed": true}', "speed"),
                        (b'{"speed": 1, "fly": 1}', "expected"), (b'{"speed": 0, "turn": NaN}', "turn"),
                        (b"\xff", "not JSON"), (b"[1]", "expected")):
        with pytest.raises(BadRequest, match=words):
            parse_command(body)


def test_malformed_requests_get_clear_errors_and_the_server_keeps_serving(graph):
    url = graph.url
    answer = raw(url, b"GARBAGE\r\n\r\n")
    assert answer.startswith(b"HTTP/1.") and b" 400 " in answer.split(b"\r\n")[0], answer[:200]
    assert b"Bad request" in answer
    assert b" 505 Invalid HTTP version" in raw(url, b"GET / HTTP/9.9\r\n\r\n").split(b"\r\n")[0]
    code, body = post(url, b"{not json")
    assert code == 400 and "not JSON" in json.loads(body)["error"]
    code, body = post(url, b'{"speed": 5}')
    assert code == 400 and "speed must be a number in [-1, 1]" in json.loads(body)["error"]
    assert post(url, b'{"speed": 1}', "text/plain")[0] == 415
    assert post(url, b"x" * 10_000)[0] == 413
    assert b" 411 " in raw(url, b"POST /cmd HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                                b"Connection: close\r\n\r\n").split(b"\r\n")[0]
    assert b" 404 " in raw(url, b"GET /nope HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")[:40]
    assert b" 405 " in raw(url, b"GET /cmd HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")[:40]
    assert b" 405 " in raw(url, b"DELETE / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")[:40]
    assert b" 403 " in raw(url, b"GET / HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n")[:40]
    # ... and everything still works: the page, a valid command, new pictures.
    with urllib.request.urlopen(url, timeout=10) as r:
        assert r.status == 200 and b"ctroad live" in r.read()
    assert post(url, b'{"speed": 0, "turn": 0}')[0] == 204
    seq = graph.status()["frames_seq"]
    assert wait_until(lambda: graph.status()["frames_seq"] > seq + 2, 20, 0.2)


def read_parts(sock: socket.socket, seconds: float) -> list[int]:
    """Read an MJPEG stream for `seconds`; the X-Stamp-Ns of every part received."""
    buf, stamps, end = b"", [], time.monotonic() + seconds
    sock.settimeout(0.5)
    while time.monotonic() < end:
        try:
            chunk = sock.recv(1 << 16)
        except socket.timeout:
            continue
        if not chunk:
            break
        buf += chunk
        while (i := buf.find(b"X-Stamp-Ns: ")) >= 0 and (j := buf.find(b"\r\n", i)) >= 0:
            stamps.append(int(buf[i + 12:j]))
            buf = buf[j:]
    return stamps


def open_stream(url: str, rcvbuf: int | None = None) -> socket.socket:
    host, port = url.split("//")[1].strip("/").split(":")
    s = socket.socket()
    if rcvbuf:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)  # before connect: a tiny window
    s.connect((host, int(port)))
    s.sendall(b"GET /stream.mjpg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
    return s


def test_a_stalled_viewer_drops_frames_and_slows_nobody(graph):
    url = graph.url
    stalled = open_stream(url, rcvbuf=4096)   # connects and never reads
    fast = open_stream(url)
    try:
        time.sleep(0.5)
        s0, t0 = graph.status(), time.monotonic()
        stamps = read_parts(fast, 8.0)
        s1, dt = graph.status(), time.monotonic() - t0
        rendered = s1["frames_seq"] - s0["frames_seq"]
        # The reading client gets (nearly) every picture the renderer made meanwhile ...
        assert rendered >= 5, (s0, s1)
        assert len(stamps) >= 0.8 * rendered - 2, (len(stamps), rendered)
        assert stamps == sorted(stamps)
        # ... playback kept its 30 Hz (its clock advanced with the wall clock) ...
        advanced_s = (s1["state"]["stamp_ns"] - s0["state"]["stamp_ns"]) / 1e9
        assert advanced_s > 0.8 * dt, (advanced_s, dt)
        # ... and the stalled one fell behind (its pictures are skipped, not queued),
        # while the reading one stays at the newest.
        lags = s1["stream_lags"]
        assert len(lags) == 2 and lags[0] <= 2 and lags[1] >= 5, lags
    finally:
        stalled.close()
        fast.close()


def test_a_stream_opened_before_the_first_picture_gets_it():
    """No graph: the server alone, a stream that starts before the renderer's first frame."""
    from ctroad.viewer.server import Hub, ViewerServer

    server = ViewerServer(Hub(), 0).start()
    try:
        s = open_stream(server.url)
        time.sleep(0.3)
        assert server.hub.streams == 1
        server.hub.frames.put((123, b"\xff\xd8jpeg\xff\xd9"))
        assert read_parts(s, 2.0) == [123]
        s.close()
    finally:
        server.stop()
