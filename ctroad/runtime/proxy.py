"""The bus proxy process: XSUB (publishers connect) ↔ XPUB (subscribers connect).

Run as ``python -m ctroad.runtime.proxy --pub ADDR --sub ADDR [--hwm N]``. It prints
``proxy ready`` once both sockets are bound, and stops on SIGINT or SIGTERM.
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
from ctroad.runtime.bus import DEFAULT_HWM


def serve(pub_addr: str, sub_addr: str, hwm: int = DEFAULT_HWM, remove: list[str] | None = None,
          secret_file: str = "") -> None:
    """Bind and forward until SIGINT or SIGTERM, then remove the paths in `remove` (the
    launcher's runtime folder and graph file: when the launcher was killed with
    SIGKILL, the proxy, which it takes down with it, is the one left to clean up).

    With `secret_file`, both sockets are CURVE servers and only clients holding the
    same secret get in (:mod:`ctroad.runtime.bus_auth`).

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
    ctx = zmq.Context()
    front = ctx.socket(zmq.XSUB)
    back = ctx.socket(zmq.XPUB)
    for s in (front, back):
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, hwm)
        s.setsockopt(zmq.RCVHWM, hwm)
    # Forward every subscription, duplicates included, so each publisher's XPUB sees
    # every late joiner and can re-send its latched messages.
    back.setsockopt(zmq.XPUB_VERBOSE, 1)
    if secret_file:
        from ctroad.runtime.bus_auth import curve_keys, secure_server, start_authenticator
        keys = curve_keys(secret_file)
        start_authenticator(ctx, keys)
        secure_server(front, keys)
        secure_server(back, keys)
    front.bind(pub_addr)
    back.bind(sub_addr)
    # The XSUB filters what it receives by its own subscriptions: take everything and
    # let the XPUB side filter per subscriber. (Publishers open their own filter: bus.py.)
    front.send(b"\x01")
    # The forwarding thread never sees a signal (an EINTR would end zmq.proxy); the
    # handlers above run in this thread, which only waits.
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="ctroad.runtime.proxy", description=__doc__)
    ap.add_argument("--pub", required=True, help="address publishers connect to (XSUB side)")
    ap.add_argument("--sub", required=True, help="address subscribers connect to (XPUB side)")
    ap.add_argument("--hwm", type=int, default=DEFAULT_HWM, help="high-water mark, messages")
    ap.add_argument("--remove", action="append", default=[], metavar="PATH",
                    help="a file or folder to remove on the way out (repeatable)")
    ap.add_argument("--secret-file", default="", help="CURVE: the graph's shared secret (bus_auth)")
    a = ap.parse_args(argv)
    serve(a.pub, a.sub, a.hwm, a.remove, a.secret_file)
    return 0


if __name__ == "__main__":
    sys.exit(main())
