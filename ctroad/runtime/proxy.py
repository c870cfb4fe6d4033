"""The bus proxy process: XSUB (publishers connect) ↔ XPUB (subscribers connect).

Run as ``python -m ctroad.runtime.proxy --pub ADDR --sub ADDR [--hwm N]``. It prints
``proxy ready`` once both sockets are bound, and stops on SIGINT or SIGTERM.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

import zmq

from ctroad.runtime.bus import DEFAULT_HWM


def serve(pub_addr: str, sub_addr: str, hwm: int = DEFAULT_HWM) -> None:
    """Bind and forward until SIGINT or SIGTERM. Raises zmq.ZMQError if an address is taken."""
    # zmq.proxy blocks in C and a signal may land on any thread, so a Python handler
    # might never run: block the signals everywhere and wait for them synchronously.
    # A thread started before us (the bootstrap's watchdog) keeps them unblocked: there
    # the default action, ending the process, is just as good.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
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
    front.bind(pub_addr)
    back.bind(sub_addr)
    # The XSUB filters what it receives by its own subscriptions: take everything and
    # let the XPUB side filter per subscriber. (Publishers open their own filter: bus.py.)
    front.send(b"\x01")
    threading.Thread(target=_forward, args=(front, back), name="proxy", daemon=True).start()
    print("proxy ready", flush=True)
    signal.sigwait({signal.SIGINT, signal.SIGTERM})
    # Nothing is held here (LINGER 0): leave at once, without joining the C loop.
    os._exit(0)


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
    a = ap.parse_args(argv)
    serve(a.pub, a.sub, a.hwm)
    return 0


if __name__ == "__main__":
    sys.exit(main())
