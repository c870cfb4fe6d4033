"""`ctroad bag play`: publish a log's messages onto a running graph's bus, paced by log time.

Replay is wall-clock paced: a message logged `d` ns after the replay window's start is
sent `d / rate` ns after replay began, with the body exactly as recorded (only the
topic name may be remapped). Alongside, the player publishes the log's time on
``/bag/clock`` (a ``ClockTick`` whose ``now_ns`` is the log time being replayed, at
`clock_hz`), so tools and wall-clock nodes can tell which moment of the log is on the
bus. It does not drive lockstep nodes: their ticks come from their launcher's driver.

The runtime's own topics (``/rt/...``) and ``/bag/clock`` are not replayed unless named
in `topics`: heartbeats, readiness or Start from a recorded graph would confuse the
running graph's launcher.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
import zmq

from ctroad.bag import BagError
from ctroad.bag.reader import BagReader
from ctroad.messages import encode
from ctroad.messages.runtime import PROBE_NAME, ClockTick
from ctroad.messages.topics import check_name, topic
from ctroad.progress import bar as progress_bar
from ctroad.runtime.bus import BusAddress, BusClient, FramingError, split
from ctroad.units import NS

BAG_CLOCK = topic("/bag/clock", ClockTick, doc="ctroad bag play: the log time being replayed", shared=True)
#: Sleep this much short of a due time, then spin: time.sleep overshoots by ~0.1-1 ms.
SPIN_NS = 300_000
READY_TIMEOUT_S = 10.0


def default_skipped(name: str) -> bool:
    """Topics not replayed unless asked for by name."""
    return name.startswith("/rt/") or name == BAG_CLOCK.name


@dataclass
class PlayOptions:
    """rate: log seconds per wall second; loops: times through the window (0: until
    stopped); start_s / duration_s: the window, in log seconds from the first message;
    topics: recorded names to play (None: all but the runtime's); exclude: names not to
    play; remap: recorded name → name to publish on; clock_hz: /bag/clock rate (0: none)."""

    rate: float = 1.0
    loops: int = 1
    start_s: float = 0.0
    duration_s: float | None = None
    topics: list[str] | None = None
    exclude: list[str] = field(default_factory=list)
    remap: dict[str, str] = field(default_factory=dict)
    clock_hz: float = 100.0

    def check(self) -> None:
        """Raises BagError on a bad value."""
        if not self.rate > 0:
            raise BagError(f"rate must be > 0, got {self.rate}")
        if self.loops < 0 or self.start_s < 0 or (self.duration_s is not None and self.duration_s <= 0):
            raise BagError("loops and start must be >= 0, duration > 0")
        if self.clock_hz < 0:
            raise BagError(f"clock rate must be >= 0 Hz, got {self.clock_hz}")
        try:
            for name in [*self.remap, *self.remap.values(), *(self.topics or [])]:
                check_name(name)
        except Exception as exc:
            raise BagError(str(exc)) from None


@dataclass
class PlayReport:
    sent: int = 0
    dropped: int = 0                  # refused by a full send queue (bus high-water mark)
    by_topic: dict[str, int] = field(default_factory=dict)
    loops: int = 0
    wall_s: float = 0.0               # from the first message sent to the last
    log_span_s: float = 0.0           # log time covered by one pass of the window
    late_us_p50: float = 0.0          # how late sends were against their due time
    late_us_p99: float = 0.0
    interrupted: bool = False

    def format(self) -> str:
        return (f"played {self.sent} messages on {len(self.by_topic)} topics in {self.wall_s:.3f} s "
                f"(log span {self.log_span_s:.3f} s × {self.loops} pass(es)); dropped {self.dropped}; "
                f"late p50 {self.late_us_p50:.0f} µs, p99 {self.late_us_p99:.0f} µs"
                + ("; interrupted" if self.interrupted else ""))


def join_bus(bus: BusAddress, ident: str, timeout_s: float = READY_TIMEOUT_S) -> BusClient:
    """An open BusClient whose messages reach the proxy: it probes its own path, as a
    Node does, since a publisher sends nothing until the proxy's subscription arrives.

    Raises:
        BagError: no probe came back within `timeout_s` (no graph on that bus).
    """
    c = BusClient(ident, bus, linger_ms=2000)
    c.open()
    c.subscribe(PROBE_NAME, c.ident)
    end = time.monotonic() + timeout_s
    while not c.ready:
        if time.monotonic() > end:
            c.close()
            raise BagError(f"could not join the bus at {bus.pub} within {timeout_s} s")
        c.send_probe()
        c.handle_subscriptions()
        if c.sub.poll(20):
            try:
                c.handle_probe(split(c.sub.recv_multipart(zmq.NOBLOCK), c.secured))
            except (FramingError, zmq.Again):
                pass
    return c


class Player:
    """Replays `path` onto the bus at `bus`. The constructor does no I/O.

    Raises (from `run`):
        BagError: bad options, an unreadable file, or a bus that cannot be joined.
    """

    def __init__(self, path: str | Path, bus: BusAddress, options: PlayOptions | None = None,
                 progress: TextIO | None = None) -> None:
        self.path = Path(path)
        self.bus = bus
        self.opt = options or PlayOptions()
        self.progress = progress
        self.stop_event = threading.Event()
        self._clock_seq = 0
        self._next_tick = 0
        self._next_show = 0.0
        self._bar = None

    # ------------------------------------------------------------------ run
    def _window(self, bag: BagReader) -> tuple[int, int | None]:
        first = next(iter(bag.messages()), None)
        if first is None:
            raise BagError(f"{self.path} holds no messages")
        start = first.log_time_ns + int(self.opt.start_s * NS)
        end = None if self.opt.duration_s is None else start + int(self.opt.duration_s * NS)
        return start, end

    def _wanted(self, name: str) -> bool:
        if self.opt.topics is not None:
            return name in self.opt.topics
        return name not in self.opt.exclude and not default_skipped(name)

    def run(self) -> PlayReport:
        """Play until the window was played `loops` times, or `stop_event` is set."""
        self.opt.check()
        rep = PlayReport()
        late: list[int] = []
        with BagReader(self.path) as bag:
            w_start, w_end = self._window(bag)
            c = join_bus(self.bus, f"bag_play/{os.getpid()}")
            self._bar = self._open_bar(w_start, w_end)
            try:
                first_sent = last_sent = 0
                n = 0
                while not self.stop_event.is_set() and (self.opt.loops == 0 or n < self.opt.loops):
                    wall0 = self._next_tick = time.monotonic_ns()
                    if n and self._bar is not None:
                        self._bar.reset()
                    last_log = w_start
                    for m in bag.messages(start_ns=w_start, end_ns=w_end):
                        if not self._wanted(m.topic):
                            continue
                        due = wall0 + int((m.log_time_ns - w_start) / self.opt.rate)
                        if not self._wait(c, due, wall0, w_start):
                            break
                        ok = c.send(self.opt.remap.get(m.topic, m.topic), m.data, latched=m.channel.latched)
                        now = time.monotonic_ns()
                        late.append(now - due)
                        first_sent = first_sent or now
                        last_sent = now
                        rep.sent += ok
                        rep.dropped += not ok
                        rep.by_topic[m.topic] = rep.by_topic.get(m.topic, 0) + 1
                        last_log = m.log_time_ns
                        self._show(m.log_time_ns - w_start, rep)
                    self._show(last_log - w_start, rep, force=True)
                    n += 1
                    rep.log_span_s = max(rep.log_span_s, (last_log - w_start) / NS)
                rep.loops = n
                rep.wall_s = (last_sent - first_sent) / NS
            except KeyboardInterrupt:
                rep.interrupted = True
            finally:
                c.close()
                if self._bar is not None:
                    self._bar.close()
        rep.interrupted = rep.interrupted or self.stop_event.is_set()
        if late:
            p50, p99 = np.percentile(np.array(late, dtype=np.float64) / 1e3, [50, 99])
            rep.late_us_p50, rep.late_us_p99 = float(p50), float(p99)
        return rep

    def _wait(self, c: BusClient, due: int, wall0: int, w_start: int) -> bool:
        """Sleep until `due` (monotonic ns), publishing /bag/clock on the way.
        Returns False if stopped."""
        period = int(NS / self.opt.clock_hz) if self.opt.clock_hz else 0
        while True:
            if self.stop_event.is_set():
                return False
            now = time.monotonic_ns()
            if period and now >= self._next_tick:
                self._clock_seq += 1
                c.send(BAG_CLOCK.name, encode(ClockTick(
                    self._clock_seq, w_start + int((now - wall0) * self.opt.rate))))
                # Ticks stay on wall0 + k·period; periods missed under load are skipped.
                self._next_tick = wall0 + ((now - wall0) // period + 1) * period
            c.handle_subscriptions()        # late joiners get recorded latched messages
            if now >= due:
                return True
            wake = due - SPIN_NS
            if period:
                wake = min(wake, self._next_tick)
            if wake > now:
                time.sleep((wake - now) / NS)

    def _open_bar(self, w_start: int, w_end: int | None):
        """The bar of log seconds played (its end unknown without a window's end)."""
        if self.progress is None:
            return None
        span = None if w_end is None else (w_end - w_start) / NS
        shape = ("{desc}: {n:.1f}/{total:.1f} s of log time |{bar}| [{elapsed}<{remaining}{postfix}]" if span
                 else "{desc}: {n:.1f} s of log time [{elapsed}{postfix}]")
        return progress_bar(span, "play", unit="s", stream=self.progress, log_every_s=1.0, bar_format=shape)

    def _show(self, done_ns: int, rep: PlayReport, force: bool = False) -> None:
        # At most four times a second: the bar's own bookkeeping must not make sends late.
        if self._bar is None:
            return
        now = time.monotonic()
        if now < self._next_show and not force:
            return
        self._next_show = now + 0.25
        self._bar.set_postfix_str(f"{rep.sent} sent, {rep.dropped} dropped", refresh=False)
        self._bar.update(done_ns / NS - self._bar.n)


def play(path: str | Path, bus: BusAddress, options: PlayOptions | None = None,
         progress: TextIO | None = sys.stderr) -> PlayReport:
    """Replay `path` onto `bus` (see `Player`)."""
    return Player(path, bus, options, progress).run()
