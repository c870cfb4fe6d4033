"""Several avatars in one world: what each hears of the others, and the world's report.

Every avatar publishes its track (:class:`ctroad.collision.others.Track`: its shown
configuration, then the key frames it has committed) once per frame, after that frame's
plan (if any) was committed; its planners and guard plan the next frame around the
others' tracks. The rule (the one :func:`ctroad.sim.runner.run_avatars` runs in one
process): a frame shown at ``t_k`` plans around every other avatar's track *after its
frame at* ``t_{k-1}`` (before the first frame: its track where it starts); an avatar
past its finish line stands where it stopped.

:class:`TrackExchange` is that rule as bookkeeping, for one avatar: in a lockstep graph
a frame waits until the tracks it needs have arrived (so the graph commits what the
in-process run commits); on a wall clock it takes the latest heard.
:func:`world_summary` is the report of all of them together.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.collision.others import Track
from ctroad.units import NS

#: `after_ns` of the track an avatar sends before its first frame.
BEFORE_FIRST = -1
#: Tracks kept per avatar (by the frame they follow): a lockstep frame needs one, a
#: late subscriber's burst must not grow memory.
KEEP = 8


def standing(name: str, after_ns: int, q: np.ndarray, distance: float) -> Track:
    """The track of an avatar whose run has ended, sent after its frame at `after_ns`:
    it stands at `q` (the rule's one statement of it, for every driver)."""
    return Track.still(name, max(after_ns, 0) / NS, q, distance)


@dataclass(frozen=True)
class Standing:
    """An avatar that has finished: where it stands from `after_ns` on."""

    after_ns: int
    q: np.ndarray
    distance: float


class TrackExchange:
    """One avatar's view of the others (`names`: every avatar, in the scene's order).

    Args:
        me: this avatar's name (its own tracks are ignored).
        exact: lockstep: a frame needs the others' tracks after exactly the frame
            before (:meth:`for_frame` returns None until they are here); otherwise
            the latest of each.
    """

    def __init__(self, me: str, names: list[str] | tuple[str, ...], *, exact: bool) -> None:
        self.me = me
        self.names = tuple(names)
        self.others = tuple(n for n in self.names if n != me)
        self.exact = exact
        self._heard: dict[str, dict[int, Track]] = {n: {} for n in self.others}
        self._latest: dict[str, Track] = {}
        self.standing: dict[str, Standing] = {}

    def add(self, track: Track, after_ns: int, final: bool) -> bool:
        """A track heard from another avatar, sent after its frame at `after_ns`;
        `final`: its run ended and it stands there from now on. Returns False for one
        that is not another avatar of this world (ignored)."""
        name = track.name
        if name not in self._heard:
            return False
        heard = self._heard[name]
        heard[after_ns] = track
        while len(heard) > KEEP:
            heard.pop(min(heard))
        self._latest[name] = track
        if final:
            self.standing[name] = Standing(after_ns, track.q[0].copy(), float(track.distances[0]))
        return True

    def track(self, name: str, after_ns: int) -> Track | None:
        """`name`'s track after its frame at `after_ns` (exact), or the latest heard."""
        stood = self.standing.get(name)
        if stood is not None and after_ns >= stood.after_ns:
            return standing(name, after_ns, stood.q, stood.distance)
        if self.exact:
            return self._heard[name].get(after_ns)
        return self._latest.get(name)

    def for_frame(self, after_ns: int) -> tuple[Track, ...] | None:
        """The others' tracks the frame after the one at `after_ns` plans around
        (BEFORE_FIRST: the first frame), in the scene's order; None while one that is
        needed has not arrived (exact only; otherwise those not heard yet are left
        out)."""
        out = []
        for name in self.others:
            t = self.track(name, after_ns)
            if t is None:
                if self.exact:
                    return None
                continue
            out.append(t)
        if self.exact:
            for heard in self._heard.values():   # older ones will not be asked for again
                for k in [k for k in heard if k < after_ns]:
                    del heard[k]
        return tuple(out)

    @property
    def all_standing(self) -> bool:
        """Every other avatar has finished."""
        return all(n in self.standing for n in self.others)

    @property
    def last_after_ns(self) -> int:
        """The latest frame after which another avatar finished (BEFORE_FIRST: none)."""
        return max((s.after_ns for s in self.standing.values()), default=BEFORE_FIRST)


def world_summary(per_avatar: dict[str, dict], *, scene: str, queue_size: int, seed: int, planner: str,
                  contacts, standoffs, sim_time_s: float, wall_time_s: float, extra: dict | None = None) -> dict:
    """The summary of a run of several avatars: passed and straight when every avatar
    was, collisions shown summed, the frames where two avatars touched (`contacts`:
    an :class:`ctroad.collision.meter.AvatarContacts` that measured every frame), the
    standoffs (:class:`ctroad.session.world_session.StandoffMeter`), and each avatar's
    own summary under ``per_avatar``."""
    sums = list(per_avatar.values())
    return {
        "scene": scene, "queue_size": queue_size, "seed": seed, "planner": planner,
        "avatars": list(per_avatar), "passed": all(s["passed"] for s in sums),
        "straight": all(s["straight"] for s in sums),
        "collisions_shown": sum(s["collisions_shown"] for s in sums),
        "avatar_contacts_shown": contacts.frames, "closest_avatars_m": round(contacts.closest, 4),
        "first_avatar_contacts": contacts.first,
        "standoffs": standoffs.count, "first_standoffs": standoffs.first,
        "sim_time_s": round(sim_time_s, 4), "wall_time_s": round(wall_time_s, 3),
        **(extra or {}),
        "per_avatar": per_avatar,
    }


def format_world_summary(summary: dict) -> str:
    """The world's line under the avatars' own summaries."""
    return (f"all passed: {summary['passed']}  frames where avatars touch: {summary['avatar_contacts_shown']}  "
            f"closest: {summary['closest_avatars_m']} m  standoffs: {summary['standoffs']}")
