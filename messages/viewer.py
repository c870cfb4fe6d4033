"""Messages for the live browser viewer: per-call planning latency beside its slack.

Playback publishes one :class:`PlanLatency` per planning call it commits or fails, so a
viewer can plot, call by call, whether planning kept up with the queue (real time
means latency < slack: the answer came before the queue ran dry).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from ctroad.messages.avatar import Count, Stamp
from ctroad.messages.codec import Message
from ctroad.messages.constraints import Range
from ctroad.messages.topics import topic


@dataclass
class PlanLatency(Message, type_name="ctroad/PlanLatency", version=1):
    """One planning call, when its answers were all in (committed or failed)."""

    stamp_ns: Stamp            # playback's run time when the call completed
    segment: Count
    success: bool
    latency_ms: Annotated[float, Range(0.0, 1e9)]   # wall clock, request sent -> all answers in
    slack_ms: Annotated[float, Range(-1e9, 1e9)]    # how long the queue could still play when the request was sent


PLAN_LATENCY = topic("/plan/latency", PlanLatency, doc="per planning call: latency and slack (ms)")
