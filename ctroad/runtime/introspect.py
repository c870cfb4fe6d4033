"""Look at a running graph: its nodes (from heartbeats), topics, messages and rates."""
from __future__ import annotations

import dataclasses
import importlib
import os
import pkgutil
import time
from typing import Iterator, TextIO

import numpy as np
import zmq

import ctroad.messages
from ctroad.messages import DecodeError, Message, decode
from ctroad.messages.runtime import HEARTBEAT, Heartbeat
from ctroad.messages.topics import check_name
from ctroad.runtime.bus import BusAddress, BusClient, FramingError, SeqTracker, split


def load_all_message_types() -> None:
    """Import every module of ctroad.messages, so any registered type can be decoded."""
    for info in pkgutil.iter_modules(ctroad.messages.__path__):
        importlib.import_module(f"ctroad.messages.{info.name}")


def _client(bus: BusAddress) -> BusClient:
    c = BusClient(f"cli/{os.getpid()}", bus, linger_ms=0)
    c.open()
    return c


def collect_heartbeats(bus: BusAddress, duration_s: float = 1.2) -> dict[str, Heartbeat]:
    """Latest heartbeat of every node heard within `duration_s` (> one heartbeat period)."""
    c = _client(bus)
    try:
        c.subscribe(HEARTBEAT.name)
        seen: dict[str, Heartbeat] = {}
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            if c.sub.poll(max(1, int(left * 1000))):
                try:
                    f = split(c.sub.recv_multipart(), c.secured)
                    hb = decode(f.body, HEARTBEAT.name, Heartbeat)
                except (FramingError, DecodeError):
                    continue
                if f.user is None or hb.node == f.user:   # not a heartbeat for another node
                    seen[hb.node] = hb
        return seen
    finally:
        c.close()


def format_value(v: object) -> str:
    if isinstance(v, np.ndarray):
        return f"array(dtype={v.dtype}, shape={v.shape})" if v.size > 8 else repr(v.tolist())
    if isinstance(v, Message):
        return format_message(v)
    return repr(v)


def format_message(msg: Message) -> str:
    """One line: ``Type{field: value, ...}``; big arrays shown by dtype and shape."""
    inner = ", ".join(f"{f.name}: {format_value(getattr(msg, f.name))}" for f in dataclasses.fields(msg))
    return f"{msg.TYPE_NAME}{{{inner}}}"


def messages(bus: BusAddress, name: str, timeout_s: float | None = None) -> Iterator[Message]:
    """Every valid message on topic `name` from now on (until `timeout_s` of silence).

    Raises:
        TopicError: bad topic name.
    """
    check_name(name)
    load_all_message_types()
    c = _client(bus)
    try:
        c.subscribe(name)
        seq = SeqTracker()
        while True:
            if not c.sub.poll(int(timeout_s * 1000) if timeout_s else -1):
                return
            try:
                f = split(c.sub.recv_multipart(), c.secured)
                if seq.accept(f):
                    yield decode(f.body, name)
            except (FramingError, DecodeError):
                continue
    finally:
        c.close()


def rates(bus: BusAddress, name: str, window_s: float = 1.0) -> Iterator[tuple[float, int, int]]:
    """(messages per second, count in window, gaps in window) every `window_s` seconds."""
    check_name(name)
    c = _client(bus)
    try:
        c.subscribe(name)
        seq = SeqTracker()
        while True:
            n, gaps0 = 0, seq.gaps
            start = time.monotonic()
            end = start + window_s
            while (left := end - time.monotonic()) > 0:
                if c.sub.poll(max(1, int(left * 1000))):
                    while True:
                        try:
                            frames = c.sub.recv_multipart(zmq.NOBLOCK)
                        except zmq.Again:
                            break
                        try:
                            if seq.accept(split(frames, c.secured)):
                                n += 1
                        except FramingError:
                            pass
            yield n / (time.monotonic() - start), n, seq.gaps - gaps0
    finally:
        c.close()


def print_nodes(beats: dict[str, Heartbeat], out: TextIO, verbose: bool = False) -> None:
    for name in sorted(beats):
        hb = beats[name]
        out.write(f"{name}  pid {hb.pid}  {hb.state}  rx {hb.rx}  tx {hb.tx}  "
                  f"tx_dropped {hb.tx_dropped}  rx_gaps {hb.rx_gaps}  refused {hb.decode_errors}  "
                  f"seq_jumps {hb.seq_jumps}\n")
        if verbose:
            for t, kinds in sorted(hb.refused.items()):
                for kind, n in sorted(kinds.items()):
                    out.write(f"    refused {n} on {t}: {kind}\n")
            for t, ty in sorted(hb.publishes.items()):
                out.write(f"    pub {t} [{ty}]\n")
            for t, ty in sorted(hb.subscribes.items()):
                out.write(f"    sub {t} [{ty}]\n")
