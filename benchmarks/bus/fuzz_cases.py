"""The attacks of benchmarks/fuzz_bus.py beyond random and refused values: each one a
case the bus, a planner, the renderer, the data-file loader or the launcher once
fell to (a crash, a stall, memory kept), as frames or files to throw at a graph.

Every frame here is framed as a client holding the graph's tool credentials (``cli``)
sends it: what such a client can do is what is tried. :func:`unauthenticated` tries
a client without any.
"""
from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import zmq

from ctroad.datafile import DataFileError
from ctroad.messages import encode
from ctroad.messages.avatar import (MAX_AVATARS, MAX_KEY_FRAMES, AvatarState, AvatarTrack, GroupPlan,
                                    PlanRequest)
from ctroad.runtime.bus import MAX_WIRE_BYTES
from ctroad.scene.model import SCENE_MAX_BYTES, load_scene

HEADER = struct.Struct("<QqBB")
REPO = Path(__file__).resolve().parents[2]


def frame(name: str, seq: int, sender: bytes, body: bytes, flags: int = 0) -> bytes:
    return name.encode() + b"\0\0" + HEADER.pack(seq, time.time_ns(), flags, len(sender)) + sender + body


def _request(dof: int, segment: int, **change) -> PlanRequest:
    base = PlanRequest(segment, 0, np.zeros(dof), 0.0, np.arange(6, dtype=np.int64) * 200_000_000, 1.0, 0.0,
                       np.zeros(2), 0.0)
    return replace(base, **change)


def costly_requests(dof: int, me: bytes) -> list[bytes]:
    """Seven requests to the end of time (times_ns [0, 2**63 - 1]: once 687 GiB and a
    crash each, past any respawn cap) and three with 64 other avatars' tracks of 1,101
    rows (10.7 MB within every field's limit: once 6.8 GB and 37.6 s of silence). Their
    segments are far from playback's own, so its answers are never confused."""
    end = encode(_request(dof, 10**9, times_ns=np.array([0, 2**63 - 1], np.int64)))
    rows = MAX_KEY_FRAMES + 1
    crowd = [AvatarTrack(f"o{i}", 0, np.arange(rows) * 0.2, np.zeros((rows, dof)), np.zeros(rows))
             for i in range(MAX_AVATARS)]
    big = encode(_request(dof, 10**9 + 1, others=crowd))
    return ([frame("/plan/request", 10**6 + i, me, end) for i in range(7)]
            + [frame("/plan/request", 10**6 + 7 + i, me, big) for i in range(3)])


def unknown_answers(n: int, me: bytes) -> list[bytes]:
    """`n` valid waist answers for segments nobody asked for (once ~53 MB kept in each
    arm planner)."""
    return [frame("/plan/waist", 10**6 + i, me, encode(GroupPlan(10**9 + i, "waist", "ctroadmap", True,
                                                                   np.zeros((5, 2)), 1, 1, 0, 0.0, False, "")))
            for i in range(n)]


def in_window_root(sender: bytes, last_seq: int, body: bytes) -> bytes:
    """A copy of a real /plan/root in the global planner's own name, at sequence
    last + 60,000: inside the window, it once made every real answer after it a
    duplicate (the avatar stood for good)."""
    return frame("/plan/root", last_seq + 60_000, sender, body)


def renderer_states(dof: int, me: bytes) -> list[bytes]:
    """A state 1000 s ahead and one with a q of 3 values (each once cost the video)."""
    ahead = AvatarState(1000 * 10**9, np.zeros(dof), 0.0, 0.0, "play", 0, False, 0, 0)
    narrow = replace(ahead, stamp_ns=1, q=np.zeros(3))
    return [frame("/avatar/state", 10**6, me, encode(ahead)), frame("/avatar/state", 10**6 + 1, me, encode(narrow))]


def oversized(me: bytes) -> list[tuple[str, bytes]]:
    """(what, frame): one beyond the largest frame a socket takes (the proxy drops the
    connection it came on, unread) and two of 50 MB within it, garbage (refused by
    each decoder, and the memory given back)."""
    return [("70 MB", frame("/cmd", 10**6, me, os.urandom(16) + bytes(MAX_WIRE_BYTES + 6 * 1024 * 1024))),
            ("50 MB", frame("/plan/request", 10**6 + 1, me, b"\xc6" + bytes(50 * 1024 * 1024))),
            ("50 MB", frame("/cmd", 10**6 + 2, me, b"\xc6" + bytes(50 * 1024 * 1024)))]


def unauthenticated(bus: dict, seconds: float = 2.0) -> tuple[int, int]:
    """A plain pyzmq client without credentials: (frames it sent, frames it received).
    The handshake never completes, so nothing gets through either way."""
    ctx = zmq.Context()
    try:
        pub, sub = ctx.socket(zmq.PUB), ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        pub.connect(bus["pub"])
        sub.connect(bus["sub"])
        sent = got = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.send(frame("/cmd", sent + 1, b"input/1", b"\x93garbage"))
            sent += 1
            if sub.poll(10):
                sub.recv()
                got += 1
        return sent, got
    finally:
        ctx.destroy(0)


# ------------------------------------------------------------------ files

def _bomb(d: Path) -> Path:
    lines = ["name: bomb", "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for prev, name in zip("abcdefgh", "bcdefghi"):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 10) + "]")
    lines += ["start: {x: 0, z: 0}", "obstacles: *i"]
    (d / "bomb.yaml").write_text("\n".join(lines) + "\n")
    return d / "bomb.yaml"


def _fifo(d: Path) -> Path:
    os.mkfifo(d / "scene.fifo")
    return d / "scene.fifo"


def _large(d: Path, mb: int, obstacles: int) -> Path:
    p = d / f"scene_{mb}mb.yaml"
    with open(p, "w") as f:
        f.write("name: large\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles:\n")
        line = "  - {{name: b{i}, type: box, center: [{i}, 1, 50], size: [0.1, 0.1, 0.1]}}\n"
        for i in range(obstacles):
            f.write(line.format(i=i))
        pad = mb * 1024 * 1024 - f.tell()
        if pad > 0:
            f.write("#" * pad + "\n")
    return p


def _many(d: Path) -> Path:
    return _large(d, 0, 5000)


FILES = {"alias bomb": _bomb, "FIFO": _fifo, "/dev/zero": lambda d: Path("/dev/zero"),
         "5 MiB scene": lambda d: _large(d, 5, 10), "40 MB scene, 524k obstacles": lambda d: _large(d, 0, 524_288),
         "5,000 obstacles": _many}
#: What the refusal of each must name: the limit.
LIMIT_WORDS = {"alias bomb": "YAML nodes", "FIFO": "a FIFO", "/dev/zero": "a character device",
               "5 MiB scene": f"limit of {SCENE_MAX_BYTES} bytes", "40 MB scene, 524k obstacles": "bytes",
               "5,000 obstacles": "limit of 4096 obstacles"}


def files(launch_file: Path) -> list[dict]:
    """Each bad scene file: refused by the loader (in process, timed) and by
    ``ctroad launch --check`` (exit 2, the file and the limit named)."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="fuzzfiles") as tmp:
        for what, make in FILES.items():
            path = make(Path(tmp))
            t0 = time.perf_counter()
            try:
                load_scene(str(path))
                message = ""
            except DataFileError as exc:
                message = str(exc)
            refused_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "ctroad", "launch", "--check", str(launch_file),
                                f"scene:={path}"], capture_output=True, text=True, timeout=120)
            rows.append({"file": what, "refused_s": round(refused_s, 3), "message": message[-160:],
                         "named": str(path) in message and LIMIT_WORDS[what] in message,
                         "launch_exit": r.returncode, "launch_s": round(time.perf_counter() - t0, 2),
                         "launch_named": str(path) in r.stderr and "Traceback" not in r.stderr})
    return rows


# ------------------------------------------------------------------ respawn cap

def respawn_cap(timeout_s: float = 60.0) -> dict:
    """launch/demo_respawn_cap.yaml: a relay that crashes after every 30 samples,
    respawned at most twice. The launch must end by itself once the cap is used up,
    exit 1, saying so."""
    with tempfile.TemporaryDirectory(prefix="fuzzcap") as tmp:
        env = dict(os.environ, CTROAD_RUNTIME_DIR=str(Path(tmp) / "rt"))
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "ctroad", "launch", str(REPO / "launch" / "demo_respawn_cap.yaml")],
                           capture_output=True, text=True, timeout=timeout_s, env=env)
        out = r.stdout + r.stderr
    return {"exit": r.returncode, "s": round(time.monotonic() - t0, 1),
            "respawns": len(re.findall(r"respawning it in", out)),
            "said": "not respawning it, its 2 respawns are used up" in out and "failed: relay" in out}
