"""Test graph relay: /demo/data → /demo/relayed, value multiplied by the latched gain.

Parameters: crash_after (int, 0: never; exit with an error after that many messages,
to test respawn).
"""
from __future__ import annotations

import dataclasses

from ctroad.messages.demo import DEMO_CONFIG, DEMO_DATA, DEMO_RELAYED, DemoConfig, DemoSample
from ctroad.runtime.node import Node, run_node


class DemoRelay(Node):
    def setup(self) -> None:
        self.gain = 1.0
        self.crash_after = self.param("crash_after", 0)
        self.n = 0
        self.out = self.publisher(DEMO_RELAYED)
        self.subscribe(DEMO_CONFIG, self.on_config)
        self.subscribe(DEMO_DATA, self.on_data)

    def on_config(self, msg: DemoConfig) -> None:
        self.gain = msg.gain
        self.log(f"gain {msg.gain} from {msg.label}")

    def on_data(self, msg: DemoSample) -> None:
        self.n += 1
        if self.crash_after and self.n > self.crash_after:
            raise RuntimeError("crash_after reached (test)")
        self.out.publish(dataclasses.replace(msg, value=msg.value * self.gain))


def main() -> None:
    """Entry point (``entry_point: ctroad.nodes.demo_relay:main`` in a launch file)."""
    run_node(DemoRelay, "demo_relay")


if __name__ == "__main__":
    main()
