"""Recorder node: writes what travels on the bus into one MCAP file.

Parameters: see ``PARAMETERS``. The file is ``out``, or ``<out_dir>/<file_name>``;
when both are empty the run folder comes from the first /scene message
(``SceneInfo.out_dir``, chosen by playback): what arrives before it is held in memory
(at most `pending_max` messages) and written first, with its own receipt times. The
open chunk is closed and handed to the OS every `flush_period_s` (a thread), so what
was received more than that long ago survives ``kill -9`` of the recorder. The launch
file, its arguments' values and each node's seed are written as MCAP metadata: the
launcher's (``NodeConfig.launch``), unless given as parameters.

Bodies are written exactly as received (no re-encoding), one channel per wire name,
but only after the codec accepted them in full (type, every field's type and value):
the log holds nothing a node would refuse, so every message validates against its
channel's JSON Schema. A topic's type is its registered type, or for a name this build
does not register, the type of its first valid message. Refused bodies are counted per
(topic, kind), logged once each, and not written; a type this build does not know
cannot be checked, so it is refused too, and so is a valid message on a new name once
the log holds MAX_CHANNELS channels. Log time is the wall clock at receipt,
publish time the sender's stamp, both ns. Losses are counted from the senders'
sequence numbers (`gaps`), taken only from messages that were accepted.

A recorder that the launcher respawned (``respawn:`` in the launch file) writes
``run.1.mcap``, ``run.2.mcap``, ... beside the first file rather than replacing it.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import threading
import time
from dataclasses import replace

import mcap

import ctroad
from ctroad.bag.writer import BagWriter
from ctroad.messages import DecodeError, decode
from ctroad.messages.avatar import SCENE, SceneInfo
from ctroad.messages.runtime import PARAMS, PROBE_NAME, NodeParams
from ctroad.messages.topics import TopicError, check_name, lookup
from ctroad.runtime.bus import FLAG_LATCHED, Frame, FramingError, SeqTracker
from ctroad.runtime.config import ENV_LAUNCHER_PID, ENV_START
from ctroad.runtime.introspect import load_all_message_types
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.runtime.parameters import Param, Parameters

DEFAULT_EXCLUDE = ["/rt/clock_ack"]
REPORT_PERIOD_NS = 1_000_000_000
#: Channels (wire names) one log holds, and nodes whose parameters it keeps: far above
#: any graph's, so valid messages on ever new names cannot grow the file's tables.
MAX_CHANNELS = 4096


def _graph_launch_file() -> str:
    """The launch file of the graph whose launcher started us ('' if none)."""
    pid = os.environ.get(ENV_LAUNCHER_PID)
    if not pid:
        return ""
    from ctroad.runtime.graphs import running_graphs
    for g in running_graphs():
        if str(g.pid) == pid:
            return g.launch_file
    return ""


def _topic_names(names: list) -> None:
    for t in names:
        check_name(t)   # TopicError says what a topic name looks like


def _listed(name: str, names: set) -> bool:
    """`name` is one of `names`, or one of them in a namespace (/a0/render/frame is
    /render/frame's in namespace a0)."""
    return name in names or any(name.endswith(n) for n in names)


class Recorder(Node):
    PARAMETERS = Parameters(
        Param("out", "", doc="the .mcap file to write (replaced if it exists)"),
        Param("out_dir", "", doc="folder of the file when out is empty"),
        Param("folder", "scene", choices=("scene", "launch"),
              doc="when out and out_dir are empty: the run folder /scene names (scene), or the launch's, "
                  "runs/<when the graph started>, as every node of it has (launch: a graph of several avatars)"),
        Param("file_name", "run.mcap", doc="file name inside out_dir (or the /scene folder)"),
        Param("pending_max", 100_000, ge=0, doc="messages held while waiting for /scene; more are refused"),
        Param("topics", [], check=_topic_names, doc="wire names to record ([]: every topic)"),
        Param("exclude", list(DEFAULT_EXCLUDE), check=_topic_names, doc="names not recorded when topics is []"),
        Param("compression", "zstd", choices=("none", "lz4", "zstd"), doc="per chunk"),
        Param("chunk_kib", 1024, ge=1, le=1 << 20, doc="a chunk is closed once it holds this much (KiB)"),
        Param("flush_period_s", 0.25, gt=0, le=3600, doc="the open chunk is handed to the OS this often"),
        Param("duration_s", 0.0, ge=0, doc="stop after this many seconds of wall time (0: never)"),
        Param("launch_file", "", doc="metadata (default: the launcher's launch file)"),
        Param("launch_args", {}, doc="metadata (default: the launcher's argument values)"),
        Param("seeds", {}, doc="metadata (default: each launched node's seed parameter)"),
    )

    def setup(self) -> None:
        load_all_message_types()
        out, out_dir = self.param("out"), self.param("out_dir")
        self.file_name = self.param("file_name")
        self.pending_max = self.param("pending_max")
        self.only = list(self.param("topics"))
        self.exclude = set(self.param("exclude"))
        self.flush_period_s = self.param("flush_period_s")
        self.duration_s = self.param("duration_s")
        self._writer_args = (self.param("compression"), self.param("chunk_kib") * 1024)
        launch = self.config.launch
        self._meta_args = (self.param("launch_file") or launch.get("file", "") or _graph_launch_file(),
                           self.param("launch_args") or launch.get("args", {}),
                           self.param("seeds") or launch.get("seeds", {}))
        self.writer: BagWriter | None = None
        # (frame, receipt time) held until /scene names the run folder
        self._pending: list[tuple[Frame, int]] | None = None
        if not (out or out_dir) and self.param("folder") == "launch":
            out_dir = str(self.config.run_folder())
        if out or out_dir:
            self._open(out or os.path.join(out_dir, self.file_name))
        else:
            if self.only and SCENE.name not in self.only:
                raise NodeError(f"topics must include {SCENE.name} when neither out nor out_dir is given "
                                "(the run folder comes from it)")
            self._pending = []
        self.rec_seq = SeqTracker()     # our own: the Node's tracker sees only its subscriptions
        self._wanted: dict[str, bool] = {}
        self._chan: dict[str, tuple[int, type]] = {}
        self.node_params: dict[str, dict] = {}
        self._reported = 0
        self.listen(self.only or None)
        self.create_timer(REPORT_PERIOD_NS, self._report)
        self._halt = threading.Event()
        self._t0 = time.monotonic()
        self.flush_error: BaseException | None = None
        self._flusher = threading.Thread(target=self._flush_loop, name="bag-flush", daemon=True)
        self._flusher.start()

    def _open(self, path: str) -> None:
        start = int(os.environ.get(ENV_START, "1") or 1)
        if start > 1:   # respawned: never replace what the earlier incarnation wrote
            stem, ext = os.path.splitext(path)
            path = f"{stem}.{start - 1}{ext}"
        self.writer = BagWriter(path, *self._writer_args).open()
        self._metadata(*self._meta_args)

    def _open_from_scene(self, f: Frame) -> None:
        """Open <SceneInfo.out_dir>/<file_name> and write what was held until now."""
        try:
            info = decode(f.body, f.name, SceneInfo)
        except DecodeError as exc:
            self.refusals.add(f.name, "cannot read the run folder from it", exc.reason)
            return
        self._open(os.path.join(info.out_dir or ".", self.file_name))
        pending, self._pending = self._pending or [], None
        for held, at, cls in pending:
            if cls is self._chan.get(held.name, (0, cls))[1]:   # a topic's first type wins
                self._record(held, cls, at)
            else:
                self.refusals.add(held.name, f"expected message type {self._chan[held.name][1].TYPE_NAME!r}")
        self.log(f"recording to {self.writer.path} ({len(pending)} earlier messages written)")

    def _metadata(self, launch_file: str, launch_args: dict, seeds: dict) -> None:
        w = self.writer
        w.add_metadata("ctroad", {
            "version": ctroad.__version__, "mcap": getattr(mcap, "__version__", ""),
            "python": sys.version.split()[0], "host": socket.gethostname(),
            "recorder": self.name, "start_time_ns": time.time_ns(), "clock_mode": self.clock.mode,
            "params": json.dumps(self.config.params, sort_keys=True)})
        w.add_metadata("launch", {"file": launch_file,
                                  "args": json.dumps(launch_args, sort_keys=True)})
        w.add_metadata("seeds", {str(k): json.dumps(v) for k, v in seeds.items()})
        if launch_file:
            try:
                with open(launch_file, "rb") as f:
                    w.add_attachment(os.path.basename(launch_file), "application/yaml", f.read())
            except OSError as exc:
                self.log(f"launch file {launch_file} not attached: {exc}", "warning")

    # ------------------------------------------------------------------ hot path
    def deliver(self, frames: list[bytes]) -> None:
        try:
            f = self.read_frame(frames)
        except FramingError:
            super().deliver(frames)       # counts and logs it once per topic
            return
        wanted = self._wanted.get(f.name)
        if wanted is None:
            wanted = f.name != PROBE_NAME and (_listed(f.name, self.only) if self.only
                                               else not _listed(f.name, self.exclude))
            if len(self._wanted) < 4096:   # garbage topic names must not grow it
                self._wanted[f.name] = wanted
        valid = True
        if wanted:
            cls = self._checked_type(f)
            valid = cls is not None
            if valid and self.rec_seq.accept(f):
                if self.writer is not None:
                    self._record(f, cls)
                else:
                    self._hold(f, cls)
        if valid and (self.subscribed(f.name) or f.name == PROBE_NAME):
            super().deliver(frames)       # Start, lockstep ticks, our own probe (refused once, above)

    def _checked_type(self, f: Frame) -> type | None:
        """The message type of `f` once its body passed the codec in full, or None
        (refused: counted and logged once per topic and kind)."""
        ch = self._chan.get(f.name)
        expected = ch[1] if ch is not None else self._topic_type(f.name)
        try:
            msg = decode(f.body, f.name, expected)
        except DecodeError as exc:
            self.refusals.add(f.name, exc.kind, exc.reason)
            return None
        if f.name not in self._chan and len(self._chan) >= MAX_CHANNELS:
            self.refusals.add(f.name, "more topics than a log holds", f"{MAX_CHANNELS} channels already")
            return None
        if f.name == PARAMS.name and isinstance(msg, NodeParams) and (
                msg.node in self.node_params or len(self.node_params) < MAX_CHANNELS):   # for the summary
            self.node_params[msg.node] = msg.params
        return type(msg)

    @staticmethod
    def _topic_type(name: str) -> type | None:
        try:
            return lookup(name).msg_type
        except TopicError:
            return None    # a remapped or unregistered name: typed by its first valid message

    def _hold(self, f: Frame, cls: type) -> None:
        """Before the run folder is known: keep the message (copied: the frame's buffer
        is the socket's) until /scene arrives, then write it with its receipt time."""
        now = time.time_ns()
        if len(self._pending) >= self.pending_max and f.name != SCENE.name:  # /scene itself always gets in
            self.refusals.add(f.name, "arrived before /scene, beyond pending_max",
                         f"more than {self.pending_max} messages arrived before /scene")
            return
        self._pending.append((replace(f, body=memoryview(bytes(f.body))), now, cls))
        if f.name == SCENE.name:
            self._open_from_scene(f)

    def _record(self, f: Frame, cls: type, now: int | None = None) -> None:
        now = time.time_ns() if now is None else now
        ch = self._chan.get(f.name)
        if ch is None:
            cid = self.writer.channel(f.name, cls.TYPE_NAME, cls.VERSION, cls, bool(f.flags & FLAG_LATCHED))
            ch = self._chan[f.name] = (cid, cls)
        self.writer.write(ch[0], now, f.stamp_ns, bytes(f.body), f.seq)

    # ------------------------------------------------------------------ housekeeping
    def _flush_loop(self) -> None:
        # A thread, not a timer: lockstep timers follow simulated time, and a silent
        # bus would leave the last messages in the open chunk forever.
        while not self._halt.wait(self.flush_period_s):
            try:
                if self.writer is not None:
                    self.writer.flush()
            except Exception as exc:   # disk full...: stop rather than record nothing
                self.flush_error = exc
                self.stop(f"writing {self.writer.path} failed: {exc}")
                return
            if self.duration_s and time.monotonic() - self._t0 >= self.duration_s:
                self.stop(f"duration of {self.duration_s} s reached")

    def _report(self) -> None:
        # Losses only: refusals are logged once per kind already, and a flood of
        # garbage must not become a line a second.
        gaps = self.rec_seq.gaps
        if gaps != self._reported:
            self._reported = gaps
            self.log(f"lost so far: {gaps} messages on the way (sequence gaps); "
                     f"{self.writer.messages if self.writer else 0} recorded", "warning")

    def stats(self) -> dict[str, int]:
        """Counters: recorded messages and bytes, sequence gaps, refused, duplicates."""
        w = self.writer
        return {"messages": w.messages if w else 0, "bytes": w.bytes if w else 0,
                "gaps": self.rec_seq.gaps, "refused": self.refusals.total,
                "duplicates": self.rec_seq.duplicates, "seq_jumps": self.rec_seq.jumps,
                "topics": len(self._chan)}

    def on_stop(self) -> None:
        self._halt.set()
        self._flusher.join(5)
        s = self.stats()
        if self.writer is None:
            self.log(f"nothing written: no /scene message named the run folder "
                     f"({len(self._pending or [])} messages discarded)", "warning")
            return
        if self.writer.is_open:
            for node, params in sorted(self.node_params.items()):
                self.writer.add_metadata(f"params/{node}", {k: json.dumps(v) for k, v in params.items()})
            self.writer.add_metadata("recorder_stats", s)
            self.writer.close()
        self.log(f"recorded {s['messages']} messages on {s['topics']} topics "
                 f"({s['bytes'] / 1e6:.2f} MB) to {self.writer.path}; dropped: {s['gaps']} lost on "
                 f"the way, {s['refused']} refused")
        if self.flush_error is not None:
            raise self.flush_error


def main() -> None:
    """Entry point (``module: ctroad.nodes.recorder`` in a launch file)."""
    run_node(Recorder, "recorder")


if __name__ == "__main__":
    main()
