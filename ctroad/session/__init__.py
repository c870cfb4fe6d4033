"""The pass test's session, sans IO: one core that every driver runs.

* :mod:`~ctroad.session.world` — what every part of a run builds the same way;
* :mod:`~ctroad.session.session` — the tick, the answer path, the tally, the summary;
* :mod:`~ctroad.session.protocol` — the segment protocol (root, waist, both arms);
* :mod:`~ctroad.session.wire` — its values as messages and back;
* :mod:`~ctroad.session.summary` — the summary's keys and their text form.

Drivers: ``ctroad run`` (:mod:`ctroad.sim.runner`), the playback, global-planner and
local-planner nodes, and ``ctroad bag rerun``.
"""
from ctroad.session.session import Session, departure, initial_configuration
from ctroad.session.world import World

__all__ = ["Session", "World", "departure", "initial_configuration"]
