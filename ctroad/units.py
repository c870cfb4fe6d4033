"""The one time unit: every time in ctroad is an integer number of nanoseconds.

Seconds appear only at the edges (parameters, summaries, a planner's key-frame
times as floats); converting goes through :data:`NS`.
"""
from __future__ import annotations

#: Nanoseconds per second.
NS = 1_000_000_000
