"""Every avatar of a world, sans IO: their sessions, what each hears of the others, how
close they come, and the world's report.

A :class:`WorldSession` holds the avatars a driver runs (``local``: every avatar of the
world in one process, or one avatar of it in a playback node beside the others' nodes)
and knows every avatar's name (the scene's order). Per frame:

    for name in world.due(now_ns):                 # the local avatars whose frame can be shown
        frame, request = world.tick(name, now_ns, command)
        ...                                         # somebody plans `request`
        world.answer(name, plan, now_ns, latency_s)
    world.frame_done(now_ns)                        # the tracks exchanged, the frame measured

The rule of the exchange (:mod:`ctroad.session.avatars`): a frame shown at ``t_k``
plans around every other avatar's track *after its frame at* ``t_{k-1}``; an avatar past
its finish line stands where it stopped. Between local avatars the session hands the
tracks over itself; a remote avatar's come through :meth:`heard`, and a local one's are
for the driver to send (:meth:`track_after`). With ``exact`` (a lockstep graph, or in
process) a frame waits for the tracks it needs; otherwise it takes the latest heard.

The world's meter measures every frame once every avatar's frame there is known (the
local ones' as shown, the others' as the first row of their tracks after it):
frames where two avatars touch, the closest they came, and **standoffs**: two avatars
within :data:`STANDOFF_M` of each other, both standing still for over
:data:`STANDOFF_S`, counted once until one of them moves.

``ctroad run`` (:func:`ctroad.sim.runner.run_avatars`, and one avatar alone) and the
playback node drive it; a crowd's world node runs all of a world's avatars in one.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ctroad.collision.meter import AvatarContacts
from ctroad.collision.others import Track
from ctroad.planning.global_planner import Command
from ctroad.playback.loop import ShownFrame
from ctroad.session.avatars import BEFORE_FIRST, TrackExchange, standing, world_summary
from ctroad.session.session import Session
from ctroad.units import NS

#: Two avatars whose roots are nearer than this (m) can reach each other: standing
#: still so for over :data:`STANDOFF_S` is a standoff.
STANDOFF_M = 1.6
#: How long (s) two avatars within reach must both stand for it to count as a standoff.
STANDOFF_S = 2.0
#: An avatar whose shown root has moved less than this (m) since a time has stood since.
STILL_M = 0.02


@dataclass
class _Shown:
    """What the meter reads of a frame."""

    q: np.ndarray
    distance: float


@dataclass
class _Avatar:
    """A local avatar's part of the world."""

    session: Session
    exchange: TrackExchange
    last: ShownFrame | None = None
    prev_ns: int = BEFORE_FIRST        # its last frame shown
    done: bool = False                  # its run has ended (it stands where it stopped)
    shown: dict[int, _Shown] = field(default_factory=dict)   # its last few frames, for the meter


class StandoffMeter:
    """Counts standoffs (see the module notes) from frames measured in time order."""

    def __init__(self) -> None:
        self._still: dict[str, tuple[float, np.ndarray]] = {}   # since when, and where
        self._open: set[frozenset[str]] = set()
        self.count = 0
        self.first: list[str] = []

    def check(self, t_s: float, roots: dict[str, np.ndarray]) -> None:
        """One frame: each avatar's shown root (x, z)."""
        for name, xz in roots.items():
            since = self._still.get(name)
            if since is None or np.hypot(*(xz - since[1])) > STILL_M:
                self._still[name] = (t_s, xz.copy())
        names = list(roots)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pair = frozenset((a, b))
                near = np.hypot(*(roots[a] - roots[b])) < STANDOFF_M
                stood = min(t_s - self._still[a][0], t_s - self._still[b][0])
                if near and stood > STANDOFF_S:
                    if pair not in self._open:
                        self._open.add(pair)
                        self.count += 1
                        if len(self.first) < 5:
                            self.first.append(f"{a}~{b} from {t_s - stood:.2f} s")
                else:
                    self._open.discard(pair)


class WorldSession:
    """The world's avatars, sans IO (module notes).

    Args:
        sessions: the local avatars' sessions by name (in the scene's order).
        names: every avatar of the world, in the scene's order (the local ones among them).
        exact: a frame waits for the others' tracks after the frame before (lockstep, in
            process); otherwise it takes the latest heard.
        measure: keep the world's meter (the contacts, the closest, the standoffs): every
            frame's, once every avatar's frame there is known. One driver of a world does.
    """

    def __init__(self, sessions: dict[str, Session], names, *, exact: bool = True, measure: bool = True):
        self.names = tuple(names)
        self.exact = exact
        self.avatars = {n: _Avatar(s, TrackExchange(n, self.names, exact=exact)) for n, s in sessions.items()}
        skeleton = next(iter(sessions.values())).world.skeleton
        self.contacts = AvatarContacts(skeleton) if measure else None
        self.standoffs = StandoffMeter()
        self.measured_ns = BEFORE_FIRST
        for name, a in self.avatars.items():   # where each local one stands, for the others' first frame
            self._hand_over(name, a.session.track(name, 0), BEFORE_FIRST, False)

    # -- the frames -----------------------------------------------------------------------------
    def others(self, name: str) -> tuple[Track, ...] | None:
        """The other avatars' tracks `name`'s next frame plans around (None: one it needs
        has not come yet; exact only)."""
        a = self.avatars[name]
        return a.exchange.for_frame(a.prev_ns)

    def due(self, now_ns: int) -> list[str]:
        """The local avatars whose frame at `now_ns` can be shown now, in the scene's
        order: those still walking whose others' tracks are here."""
        return [n for n, a in self.avatars.items() if not a.done and self.others(n) is not None]

    def tick(self, name: str, now_ns: int, command: Command) -> tuple[ShownFrame, object]:
        """`name`'s frame at `now_ns` (its session's tick, the others as it heard them):
        (the frame, the plan request due now or None)."""
        a = self.avatars[name]
        frame, request = a.session.tick(now_ns, command, self.others(name))
        a.last, a.prev_ns = frame, now_ns
        a.shown[now_ns] = _Shown(frame.q.copy(), float(frame.distance))
        while len(a.shown) > 4:
            a.shown.pop(min(a.shown))
        return frame, request

    def answer(self, name: str, plan, now_ns: int, latency_s: float) -> bool:
        """A planning call's answer for `name` (see :meth:`Session.answer`)."""
        return self.avatars[name].session.answer(plan, now_ns, latency_s)

    def finish(self, name: str) -> None:
        """`name`'s run has ended: from its last frame on it stands where it stopped."""
        self.avatars[name].done = True

    def track_after(self, name: str, after_ns: int) -> tuple[Track, bool]:
        """A local avatar's track after its frame at `after_ns` and whether it is final
        (it stands there for good): what the others plan around next."""
        a = self.avatars[name]
        if a.done:
            return standing(name, after_ns, a.last.q, a.last.distance), True
        return a.session.track(name, after_ns), False

    def frame_done(self, now_ns: int) -> dict[str, tuple[Track, bool]]:
        """The frame at `now_ns` is shown (and its plans answered) for every local avatar
        due: their tracks after it, handed to the other local avatars and returned (for a
        driver to send to remote ones); then every frame every avatar has shown is
        measured."""
        out = {}
        for name, a in self.avatars.items():
            if a.prev_ns != now_ns:
                continue
            track, final = self.track_after(name, now_ns)
            self._hand_over(name, track, now_ns, final)
            out[name] = (track, final)
        self.measure()
        return out

    def _hand_over(self, name: str, track: Track, after_ns: int, final: bool) -> None:
        for other, b in self.avatars.items():
            if other != name:
                b.exchange.add(track, after_ns, final)

    def heard(self, track: Track, after_ns: int, final: bool) -> bool:
        """A remote avatar's track after its frame at `after_ns` (final: it stands for
        good). False for one that is not a remote avatar of this world (ignored)."""
        if track.name in self.avatars or track.name not in self.names:
            return False
        for a in self.avatars.values():
            a.exchange.add(track, after_ns, final)
        self.measure()
        return True

    # -- the meter ------------------------------------------------------------------------------
    def measure(self) -> None:
        """Every frame not measured yet whose every avatar's frame is known, in order."""
        if self.contacts is None:
            return
        viewer = next(iter(self.avatars.values()))
        while True:
            frames = sorted({t for a in self.avatars.values() for t in a.shown if t > self.measured_ns})
            if not frames:
                return
            t = frames[0]
            shown = {}
            for name in self.names:
                a = self.avatars.get(name)
                if a is not None:
                    got = a.shown.get(t)
                    if got is None and a.done and t >= a.prev_ns:
                        got = _Shown(a.last.q, a.last.distance)
                else:
                    # a remote avatar's frame at t: the first row of its track after it
                    track = viewer.exchange.track(name, t)
                    got = None if track is None else _Shown(track.q[0], float(track.distances[0]))
                if got is None:
                    return            # not all known yet
                shown[name] = got
            self.contacts.check(t, shown)
            self.standoffs.check(t / NS, {n: s.q[:2] for n, s in shown.items()})
            self.measured_ns = t

    # -- the report -----------------------------------------------------------------------------
    @property
    def all_done(self) -> bool:
        """Every local avatar's run has ended."""
        return all(a.done for a in self.avatars.values())

    def summary(self, per_avatar: dict[str, dict], *, scene: str, queue_size: int, seed: int, planner: str,
                sim_time_s: float, wall_time_s: float, extra: dict | None = None) -> dict:
        """The world's summary (:func:`world_summary`) over the avatars' own summaries,
        with the meter's figures."""
        return world_summary(per_avatar, scene=scene, queue_size=queue_size, seed=seed, planner=planner,
                             contacts=self.contacts, standoffs=self.standoffs, sim_time_s=sim_time_s,
                             wall_time_s=wall_time_s, extra=extra)

