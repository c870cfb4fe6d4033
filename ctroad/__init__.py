"""ctroad: a walking humanoid avatar whose upper body avoids obstacles in real time.

The library implements the C-T space roadmap method (activity graphs extended along
the walking path's time axis, searched depth-first under a goal function) and the
node runtime that runs it as a graph of processes. See README.md.
"""
from __future__ import annotations

__version__ = "0.1.0"


class CtroadError(Exception):
    """Root of every error this package raises on purpose."""
