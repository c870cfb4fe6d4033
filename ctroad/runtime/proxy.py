"""The bus proxy process: XSUB (publishers connect) ↔ XPUB (subscribers connect).

Run as ``python -m ctroad.runtime.proxy --pub ADDR --sub ADDR [--hwm N]
[--secret-file FILE --admit NAME ...]``. It prints ``proxy ready`` once both sockets
are bound, and stops on SIGINT or SIGTERM.

With a secret file (every launched graph) both sockets are secured servers (PLAIN on
ipc, CURVE on tcp), the ZAP handler admits the credentials of the names given (and
the tools': :mod:`ctroad.runtime.bus_auth`), and each frame is forwarded with a second frame
holding its sender's authenticated name, so receivers can refuse a frame that claims
another sender. Publishers send one frame per message: a message of several frames is
dropped here (logged once per sender). Without one it is libzmq's own proxy, which
forwards the frames as they come (a bus without authentication: benchmarks, tests).
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import threading
import time

import zmq

from ctroad.runtime import memory
from ctroad.runtime.bus import DEFAULT_HWM, MAX_CONTROL_BYTES, MAX_WIRE_BYTES
from ctroad.runtime.bus_auth import ZapHandler, read_token, secure_server

#: Messages forwarded in one turn of a direction before the other is looked at.
BATCH = 1000
#: How long the stamping loop waits for a frame before it looks at its stop flag, ms.
POLL_MS = 200


def serve(pub_addr: str, sub_addr: str, hwm: int = DEFAULT_HWM, remove: list[str] | None = None,
          secret_file: str = "", admit: list[str] | None = None) -> None:
    """Bind and forward until SIGINT or SIGTERM, then remove the paths in `remove` (the
    launcher's runtime folder and graph file: when the launcher was killed with
    SIGKILL, the proxy, which it takes down with it, is the one left to clean up).

    With `secret_file`, both sockets are secured, only the credentials of the names
    in `admit` and of the tools get in, and every frame goes out stamped with its
    sender's name (:mod:`ctroad.runtime.bus_auth`).

    Raises:
        zmq.ZMQError: an address is taken.
        SecretError: the secret file is unusable.
    """
    # A plain flag, not an Event: Event.set() in a handler can deadlock on the Event's
    # own lock when the signal lands while this thread holds it inside wait().
    stop = [False]

    def on_signal(*_: object) -> None:
        stop[0] = True
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    memory.large_blocks_mapped()
    ctx = zmq.Context()
    front = ctx.socket(zmq.XSUB)
    back = ctx.socket(zmq.XPUB)
    for s in (front, back):
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, hwm)
        s.setsockopt(zmq.RCVHWM, hwm)
    front.setsockopt(zmq.MAXMSGSIZE, MAX_WIRE_BYTES)     # what the codec could take, no more
    back.setsockopt(zmq.MAXMSGSIZE, MAX_CONTROL_BYTES)   # subscriptions only
    # Forward every subscription, duplicates included, so each publisher's XPUB sees
    # every late joiner and can re-send its latched messages.
    back.setsockopt(zmq.XPUB_VERBOSE, 1)
    if secret_file:
        token = read_token(secret_file)
        ZapHandler(ctx, token, admit or ()).start()
        secure_server(front, token, pub_addr)
        secure_server(back, token, sub_addr)
    front.bind(pub_addr)
    back.bind(sub_addr)
    # The XSUB filters what it receives by its own subscriptions: take everything and
    # let the XPUB side filter per subscriber. (Publishers open their own filter: bus.py.)
    front.send(b"\x01")
    if secret_file:
        # In this thread, which takes the signals: a loop in another thread measured
        # ~100 µs a hop dearer.
        print("proxy ready", flush=True)
        _forward_stamped(front, back, stop)
    else:
        # libzmq's loop never sees a signal (an EINTR would end zmq.proxy); the handlers
        # above run in this thread, which only waits.
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        threading.Thread(target=_forward, args=(front, back), name="proxy", daemon=True).start()
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
        print("proxy ready", flush=True)
        turns = 0
        while not stop[0]:          # a signal taken by another thread is seen within 0.2 s
            time.sleep(0.2)
            turns += 1
            if turns % 5 == 0:      # the queues of a burst of large frames, back to the OS
                memory.trim()
    for path in remove or ():
        shutil.rmtree(path, ignore_errors=True) if os.path.isdir(path) else _unlink(path)
    # Nothing is held here (LINGER 0): leave at once, without joining the C loop.
    os._exit(0)


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _forward(front: zmq.Socket, back: zmq.Socket) -> None:
    try:
        zmq.proxy(front, back)
    except zmq.ContextTerminated:
        pass


def _forward_stamped(front: zmq.Socket, back: zmq.Socket, stop: list[bool]) -> None:
    """Forward each publisher's frame with its sender's authenticated name (ZAP
    User-Id) as a second frame, and the subscriptions back, until `stop[0]` (set by a
    signal handler: seen within POLL_MS). Each wake-up drains both sides (by their
    EVENTS, at most BATCH messages each); the heap is trimmed about once a second."""
    poller = zmq.Poller()
    poller.register(front, zmq.POLLIN)
    poller.register(back, zmq.POLLIN)
    stamps: dict[str, bytes] = {}
    multipart_from: set[str] = set()
    events, pollin, more = zmq.EVENTS, zmq.POLLIN, zmq.SNDMORE
    front_events, back_events = front.get, back.get   # bound once: this is the bus's hot loop
    receive, forward = front.recv, back.send
    next_trim = time.monotonic() + 1.0
    while not stop[0]:
        poller.poll(POLL_MS)
        n = 0
        while n < BATCH and back_events(events) & pollin:
            front.send(back.recv())
            n += 1
        n = 0
        while n < BATCH and front_events(events) & pollin:
            n += 1
            frame = receive(copy=False)
            try:
                user = frame.get("User-Id")
            except zmq.ZMQError:     # not through ZAP: cannot happen on a secured socket
                _drop_rest(front)
                continue
            if frame.more:
                _drop_rest(front)
                if user not in multipart_from and len(multipart_from) < 256:
                    multipart_from.add(user)
                    print(f"warning: dropped a message of several frames from {user!r} "
                          "(further ones from it are dropped without a line)", file=sys.stderr, flush=True)
                continue
            stamp = stamps.get(user)
            if stamp is None:
                stamp = stamps[user] = user.encode()
            forward(frame, more, copy=False)
            forward(stamp)
        frame = None   # not kept until the next message: it may be a large one
        if time.monotonic() >= next_trim:   # the queues of a burst of large frames, back to the OS
            memory.trim()
            next_trim = time.monotonic() + 1.0


def _drop_rest(sock: zmq.Socket) -> None:
    while sock.getsockopt(zmq.RCVMORE):
        sock.recv(copy=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ctroad.runtime.proxy", description=__doc__)
    ap.add_argument("--pub", required=True, help="address publishers connect to (XSUB side)")
    ap.add_argument("--sub", required=True, help="address subscribers connect to (XPUB side)")
    ap.add_argument("--hwm", type=int, default=DEFAULT_HWM, help="high-water mark, messages")
    ap.add_argument("--remove", action="append", default=[], metavar="PATH",
                    help="a file or folder to remove on the way out (repeatable)")
    ap.add_argument("--secret-file", default="", help="CURVE: the graph's secret (bus_auth)")
    ap.add_argument("--admit", action="append", default=[], metavar="NAME",
                    help="with --secret-file: a sender name whose key gets in (repeatable; the tools' always do)")
    a = ap.parse_args(argv)
    serve(a.pub, a.sub, a.hwm, a.remove, a.secret_file, a.admit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
