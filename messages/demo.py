"""Small message types and topics of the runtime's test graph (source → relay → sink)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.messages.codec import Message
from ctroad.messages.topics import topic


@dataclass
class DemoSample(Message, type_name="ctroad/DemoSample", version=1):
    """One sample of the test source. `payload` pads the message to a chosen size."""

    seq: int
    stamp_ns: int
    value: float
    payload: np.ndarray


@dataclass
class DemoAck(Message, type_name="ctroad/DemoAck", version=1):
    """The sink's answer to sample `seq` (lets the source hold lockstep time)."""

    seq: int


@dataclass
class DemoConfig(Message, type_name="ctroad/DemoConfig", version=1):
    """A latched setting published once (tests that late joiners get it)."""

    gain: float
    label: str


DEMO_DATA = topic("/demo/data", DemoSample, doc="samples from demo_source")
DEMO_RELAYED = topic("/demo/relayed", DemoSample, doc="samples after demo_relay")
DEMO_ACK = topic("/demo/ack", DemoAck, doc="demo_sink's answers")
DEMO_CONFIG = topic("/demo/config", DemoConfig, latched=True, doc="demo gain (latched)")
