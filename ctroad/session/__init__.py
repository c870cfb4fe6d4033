"""The pass test's session, sans IO: one core that every driver runs.

* :mod:`~ctroad.session.world` — what every part of a run builds the same way;
* :mod:`~ctroad.session.session` — the tick, the answer path, the tally, the summary;
* :mod:`~ctroad.session.protocol` — the segment protocol (root, waist, both arms);
* :mod:`~ctroad.session.wire` — its values as messages and back;
* :mod:`~ctroad.session.summary` — the summary's keys and their text form.

Drivers: ``ctroad run`` (:mod:`ctroad.sim.runner`), the playback, global-planner and
local-planner nodes, and ``ctroad bag rerun``.
"""
from __future__ import annotations

import importlib

# Loaded on first use: ctroad.session.parameters, which every node module and
# `ctroad run --help` read, must not load the worlds and the collision kernels.
_EXPORTS = {"Session": "session", "departure": "session", "initial_configuration": "session", "World": "world"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"ctroad.session.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'ctroad.session' has no attribute {name!r}")
