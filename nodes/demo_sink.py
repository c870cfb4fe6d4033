"""Test graph sink: records /demo/relayed and answers each sample on /demo/ack.

Parameters: out (str, "": a file to write one line per sample, ``seq value clock_ns``,
flushed every second and on stop), expect (int, 0: log once that many arrived),
ack (bool, false: answer each sample on /demo/ack).
"""
from __future__ import annotations

from ctroad.messages.demo import DEMO_ACK, DEMO_RELAYED, DemoAck, DemoSample
from ctroad.runtime.node import Node, run_node


class DemoSink(Node):
    def setup(self) -> None:
        path = self.param("out", "")
        self.expect = self.param("expect", 0)
        self.file = open(path, "w", buffering=1 << 16) if path else None
        self.acker = self.publisher(DEMO_ACK) if self.param("ack", False) else None
        self.seqs: set[int] = set()
        self.subscribe(DEMO_RELAYED, self.on_sample)
        self.create_timer(1_000_000_000, self.report)

    def on_sample(self, msg: DemoSample) -> None:
        self.seqs.add(msg.seq)
        if self.file:
            self.file.write(f"{msg.seq} {msg.value!r} {self.clock.now_ns()}\n")
        if self.acker:
            self.acker.publish(DemoAck(msg.seq))
        if self.expect and len(self.seqs) == self.expect:
            self.log(f"received all {self.expect} samples")

    def report(self) -> None:
        if self.file:
            self.file.flush()
        self.log(f"received {len(self.seqs)} samples, max seq {max(self.seqs, default=0)}")

    def on_stop(self) -> None:
        self.log(f"stopping with {len(self.seqs)} samples")
        if self.file:
            self.file.close()


def main() -> None:
    """Entry point (``entry_point: ctroad.nodes.demo_sink:main`` in a launch file)."""
    run_node(DemoSink, "demo_sink")


if __name__ == "__main__":
    main()
