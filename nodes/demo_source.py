"""Test graph source: publishes DemoSample on /demo/data at a fixed rate.

Parameters: rate_hz (float, 1000), count (int, 0 = no limit), payload_bytes (int, 16),
seed (int, 0), gain (float, 1.0: sent once, latched, on /demo/config), hold_for_ack
(bool, false: hold lockstep time until /demo/ack answers each sample).
"""
from __future__ import annotations

import numpy as np

from ctroad.messages.demo import DEMO_ACK, DEMO_CONFIG, DEMO_DATA, DemoAck, DemoConfig, DemoSample
from ctroad.runtime.node import Node, run_node
from ctroad.units import NS


class DemoSource(Node):
    def setup(self) -> None:
        rate = self.param("rate_hz", 1000.0)
        self.count = self.param("count", 0)
        self.payload = np.zeros(self.param("payload_bytes", 16), dtype=np.uint8)
        self.rng = np.random.default_rng(self.param("seed", 0))
        self.hold_for_ack = self.param("hold_for_ack", False)
        self.out = self.publisher(DEMO_DATA)
        self.publisher(DEMO_CONFIG).publish(DemoConfig(self.param("gain", 1.0), self.name))
        if self.hold_for_ack:
            self.subscribe(DEMO_ACK, self.on_ack)
        self.seq = 0
        self.timer = self.create_timer(int(round(NS / rate)), self.tick)

    def tick(self) -> None:
        if self.count and self.seq >= self.count:
            self.timer.cancel()
            self.log(f"sent all {self.count} samples")
            return
        self.seq += 1
        if self.hold_for_ack:
            self.hold(self.seq)
        self.out.publish(DemoSample(self.seq, self.clock.now_ns(), float(self.rng.random()), self.payload))

    def on_ack(self, msg: DemoAck) -> None:
        self.release(msg.seq)


def main() -> None:
    """Entry point (``entry_point: ctroad.nodes.demo_source:main`` in a launch file)."""
    run_node(DemoSource, "demo_source")


if __name__ == "__main__":
    main()
