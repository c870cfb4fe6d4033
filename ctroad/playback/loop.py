"""The paper's control loop: flow A (plan), B (play), C (reset), as a pure object.

:class:`Playback` owns the key-frame queue and decides, by the clock it is given,
what to show and when to ask for a plan; it never plans itself. The in-process
runner and the playback node drive it the same way::

    pb.command(now_ns, cmd)          # the user's latest command
    frame = pb.show(now_ns)          # flow B: interpolate, guard, consume
    req = pb.want_plan(now_ns)       # flow A: a SegmentRequest, or None
    ...                              # somebody plans req
    pb.on_plan(plan)                 # commit if all four groups succeeded

Rules (PAPER.md section 5, made exact):
* A plan is requested when the queue was reset, or once more than one key frame
  has been consumed since the last request; after a failure, again one
  ``T_interval`` later. The request starts at the queue's tail (at the shown
  configuration after a reset) and asks for ``n + lookahead_frames`` key frames;
  of a successful answer, the first ``n - pending`` frames are committed (the rest
  was look-ahead). After a failure the request grows by ``adaptive_lookahead``
  frames (up to twice that) until the avatar is a metre past the failure.
* Only one request is outstanding; an answer for another segment id is stale and
  is dropped.
* An anytime answer (a prefix of the key frames asked for) is committed up to the
  look-ahead's worth of frames before its end, the look-ahead the request asked for
  (with the boost after a failure), so what is committed still has a free way on;
  when that leaves room in the queue the next request is due at once, and when it
  leaves nothing the call counts as failed.
* Flow C resets the queue to the shown configuration: when the queue runs dry
  while the user wants to move, when the user stops, when the command's
  direction reverses, and when the guard refuses a frame.
* The guard: every configuration to be shown is collision-checked first; one that
  collides is counted in ``collisions_shown`` and, with the guard on, not shown.
* The right of way (several avatars): an avatar commits no key frame near another
  that comes before it in the scene's order (:attr:`Playback.yields_to`) past what
  that one had committed when the request was made; what it held back it asks for
  again once that one has committed further (:meth:`Playback._right_of_way`).
"""
from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.avatar.walk_cycle import leg_angles
from ctroad.collision.checker import CollisionChecker, Contact
from ctroad.collision.others import Track, right_of_way
from ctroad.params import Params
from ctroad.planning.global_planner import Command, Lane
from ctroad.planning.segment import SegmentPlan, SegmentRequest
from ctroad.playback.queue import KeyFrameQueue
from ctroad.units import NS


class Flow(str, enum.Enum):
    PLAN = "plan"    # A
    PLAY = "play"    # B
    RESET = "reset"  # C


#: How far (m) off its lane a committed root path must go to count as a detour.
DETOUR_M = 0.1


def _horizon_ns(track: Track) -> int:
    """When a track's last committed key frame is (ns)."""
    return int(round(float(track.times_s[-1]) * NS))


@dataclass
class PlaybackStats:
    frames_shown: int = 0
    collisions_shown: int = 0     # frames whose configuration collided (see module doc)
    self_collisions_shown: int = 0  # of which with the avatar's own body (torso, pelvis, head)
    avatar_collisions_shown: int = 0  # of which with another avatar (as its track has it)
    guard_checks: int = 0
    guard_s: float = 0.0          # wall time the guard's checks took (s)
    requests: int = 0
    answers: int = 0
    successes: int = 0
    failures: int = 0
    stale_answers: int = 0
    timeouts: int = 0             # requests abandoned because their answer never came
    resets: int = 0
    starvations: int = 0          # the queue ran dry while the user wanted to move
    keyframes_committed: int = 0
    prefixes: int = 0             # answers shorter than the queue's room (anytime prefixes)
    waits: int = 0                # segments committed slower than asked (or standing): something moved across
    detours: int = 0              # segments committed that leave the lane by more than DETOUR_M
    yields: int = 0               # answers cut short or held back for an avatar with the right of way
    contacts: list[Contact] = field(default_factory=list)  # first few, for diagnosis


@dataclass(frozen=True)
class ShownFrame:
    time_ns: int
    q: np.ndarray       # (D,) configuration shown (legs included)
    distance: float
    flow: Flow
    queue_length: int
    colliding: bool     # the sampled configuration collided (shown only without the guard)


class Playback:
    def __init__(self, skeleton: Skeleton, checker: CollisionChecker, params: Params, queue_size: int, *,
                 start: np.ndarray, lane: Lane, guard: bool = True, lookahead_frames: int = 0,
                 adaptive_lookahead: int = 0, now_ns: int = 0, keep_history: bool = False,
                 yields_to: tuple[str, ...] = ()):
        self.skeleton = skeleton
        self.checker = checker
        self.params = params
        self.guard = guard
        self.lookahead_frames = int(lookahead_frames)
        self.adaptive_lookahead = int(adaptive_lookahead)
        self._boost = 0
        self._boost_until_m = 0.0
        self.interval_ns = int(round(params.t_interval_s * NS))
        self.queue = KeyFrameQueue(skeleton, queue_size, self.interval_ns, keep_history=keep_history)
        self.lane = lane
        self.stats = PlaybackStats()
        self._cmd = Command()
        self._segment = 0
        self._outstanding: SegmentRequest | None = None
        self._consumed_since_request = 0
        self._retry_at_ns: int | None = None
        self._dry = False
        self.flow = Flow.RESET
        q = np.asarray(start, dtype=float)
        self._shown_q = q
        self._shown_distance = 0.0
        self.queue.reset(now_ns, q, 0.0)
        self._needs_plan = False
        self.others: tuple = ()   # the other avatars' tracks (set each frame by whoever knows them)
        # The avatars with the right of way over this one (None: off). It holds within
        # Params.right_of_way_m, root to root: two avatars that close at a key frame's time
        # can touch there or within a key frame of it (an arm reaches ~0.9 m from the root,
        # and each walks ~0.25 m in a key-frame interval).
        self.yields_to = right_of_way(yields_to, params)
        self._waiting_for: tuple[str, int] | None = None   # (name, its horizon in ns): ask again once it commits on

    @property
    def _other_names(self) -> set[str]:
        return {t.name for t in self.others}

    def track(self, name: str, now_ns: int) -> Track:
        """This avatar's committed near future after the frame shown at `now_ns`, for the
        other avatars to plan around (:class:`ctroad.collision.others.Track`): the shown
        configuration now, then the key frames after now."""
        frames = [f for f in self.queue.frames if f.time_ns > now_ns]
        times = np.array([now_ns / NS] + [f.time_ns / NS for f in frames])
        q = np.stack([self._shown_q] + [f.q for f in frames])
        return Track(name, times, q, np.array([self._shown_distance] + [f.distance for f in frames]))

    @property
    def outstanding(self) -> SegmentRequest | None:
        """The request waiting for its answer, if any."""
        return self._outstanding

    def abandon(self, now_ns: int) -> None:
        """Give up on the outstanding request (its answer is overdue: a planner died):
        counted as a failed call, retried one T_interval later."""
        if self._outstanding is not None:
            self._outstanding = None
            self.stats.answers += 1
            self.stats.failures += 1
            self.stats.timeouts += 1
            self._retry_at_ns = now_ns + self.interval_ns

    # -- inputs --------------------------------------------------------------------------
    def command(self, now_ns: int, cmd: Command) -> None:
        previous = self._cmd
        self._cmd = cmd
        if abs(cmd.turn) > 1e-9 or abs(previous.turn) > 1e-9:
            root = self._shown_q[self.skeleton.group_slice("root")]
            self.lane = Lane(root[:2].copy(), float(root[2]))
        if cmd.direction != previous.direction or (cmd.turn != previous.turn and cmd.direction != 0):
            self._reset(now_ns)
            self._needs_plan = cmd.direction != 0

    def on_plan(self, plan: SegmentPlan, now_ns: int) -> bool:
        """Commit a segment if it answers the outstanding request and every group
        succeeded. Returns whether it was committed."""
        req = self._outstanding
        if req is None or plan.segment_id != req.segment_id:
            self.stats.stale_answers += 1
            return False
        self._outstanding = None
        self.stats.answers += 1
        if not plan.success:
            self.stats.failures += 1
            self._retry_at_ns = now_ns + self.interval_ns
            if self.adaptive_lookahead:
                self._boost = min(self._boost + self.adaptive_lookahead, 2 * self.adaptive_lookahead)
                self._boost_until_m = req.start_distance + 1.0
            return False
        self.stats.successes += 1
        self._retry_at_ns = None
        free = self.queue.free_slots(now_ns)
        tail = self.queue.tail
        if tail.time_ns != int(round(req.times_s[0] * NS)):
            self.stats.stale_answers += 1  # the queue was reset while planning
            return False
        k = len(plan.distances) - 1           # key frames answered (fewer for a prefix)
        # Of a prefix, the frames with the look-ahead's worth of free frames after them:
        # committing its last frames could walk into a dead end the look-ahead exists for.
        # The look-ahead is the one the request asked for, with the boost after a failure:
        # near where a call failed, a prefix that was cut short by the deadline is the
        # search's first guess, and committing it walked the avatar into the very dead end
        # (a beam met upright, too close to bend under) again after every back-off.
        reserve = len(req.times_s) - 1 - self.queue.size
        m = min(free, k - reserve if plan.partial else k)
        qs = np.repeat(req.start[None, :], k, axis=0)
        for group, frames in plan.frames.items():
            qs[:, self.skeleton.group_slice(group)] = frames
        qs[:, self.skeleton.group_slice("legs")] = leg_angles(self.skeleton, plan.distances[1:])
        way, self._waiting_for = self._right_of_way(req, qs, m, now_ns)
        if way < m:
            self.stats.yields += 1
            self._needs_plan = True   # the rest, once the one it waits for has committed on
            if way < 1:
                return False          # a plan, not a failure: nothing of it may be committed yet
            m = way
        if m < 1:
            self.stats.successes -= 1
            self.stats.failures += 1
            self._retry_at_ns = now_ns + self.interval_ns
            return False
        times = [tail.time_ns + (i + 1) * self.interval_ns for i in range(m)]
        self.queue.commit(times, qs[:m], plan.distances[1:m + 1])
        self.stats.keyframes_committed += m
        self._count_ways(req, plan, m)
        if m < free and self._waiting_for is None:
            # an anytime prefix that leaves room in the queue: ask again at once
            self.stats.prefixes += 1
            self._needs_plan = True
        self._dry = False
        self.flow = Flow.PLAY
        return True

    def _right_of_way(self, req: SegmentRequest, qs: np.ndarray, m: int,
                      now_ns: int) -> tuple[int, tuple[str, int] | None]:
        """How many of the answer's first `m` key frames (qs: the answer's configurations)
        come before the first that must wait for an avatar with the right of way, and
        which one it waits for (its name and its horizon, ns; None: none).

        Avatars plan in the same frame around each other's tracks as they were after the
        frame before: where two both commit key frames past what the other had committed,
        neither planned around the other's frames there (each saw the other's arms held
        as they were), and their arms can meet. So of two avatars that are near (roots
        within ``right_of_way_m`` at a key frame's time), the one that comes later in
        the scene's order commits no key frame past the other's committed track (as its
        request carried it); the other's frames there are planned first, and this one's
        around them at its next request. An avatar that has committed nothing ahead
        (standing, or finished, or gone: its last key frame before `now_ns`) holds no
        one up: its next plan sees this one's frames."""
        if not self.yields_to or m < 1:
            return m, None
        root = self.skeleton.group_slice("root")
        times = np.asarray(req.times_s[1:m + 1], float)
        times_ns = np.rint(times * NS).astype(np.int64)
        way, waiting = m, None
        for track in req.others:
            if track.name not in self.yields_to or len(track.times_s) < 2:
                continue
            horizon_ns = _horizon_ns(track)
            if horizon_ns < now_ns:
                continue
            where, _ = track.predicted().sample(times)
            near = np.hypot(*(where[:, :2] - qs[:m, root][:, :2]).T) < self.params.right_of_way_m
            held = np.nonzero(near & (times_ns > horizon_ns))[0]
            if len(held) and held[0] < way:
                way, waiting = int(held[0]), (track.name, horizon_ns)
        return way, waiting

    def _count_ways(self, req: SegmentRequest, plan: SegmentPlan, m: int) -> None:
        """A committed segment that walked less than the user asked (the global planner
        slowed or stood for something moving) is a wait; one whose root leaves the lane
        by more than :data:`DETOUR_M` (to go around what the torso cannot pass) a detour."""
        if req.command.direction == 0:
            return
        asked = self.params.walk_speed * abs(req.command.speed) * (req.times_s[m] - req.times_s[0])
        if abs(plan.distances[m] - plan.distances[0]) < 0.95 * asked:
            self.stats.waits += 1
        root = plan.frames.get("root")
        if root is not None and abs(req.command.turn) < 1e-9 and \
                max(abs(req.lane.coords(p[:2])[1]) for p in root[:m]) > DETOUR_M:
            self.stats.detours += 1

    # -- flow B ----------------------------------------------------------------------------
    def show(self, now_ns: int) -> ShownFrame:
        consumed = self.queue.consume(now_ns)
        self._consumed_since_request += consumed
        q, distance = self.queue.sample(now_ns)
        q[self.skeleton.group_slice("legs")] = leg_angles(self.skeleton, distance)[0]
        colliding = False
        # Where things move, a frame that shows the same pose may still be hit.
        if self.checker.moving or self.others or not np.array_equal(q, self._shown_q):
            self.stats.guard_checks += 1
            # Another avatar shows, by now, where its track is now or (if it stopped)
            # where it was when it sent the track: checked over the time in between.
            now = now_ns / NS
            since = min((float(t.times_s[0]) for t in self.others), default=now)
            t0 = time.perf_counter()
            contacts = self.checker.contacts(q, span=(min(since, now), now),
                                             movers=self.checker.movers(self.others) if self.others else None)
            self.stats.guard_s += time.perf_counter() - t0
            colliding = bool(contacts)
            if colliding:
                self.stats.collisions_shown += 1
                self.stats.self_collisions_shown += any(c.other.startswith("self:") for c in contacts)
                self.stats.avatar_collisions_shown += any(c.other.split(":")[0] in self._other_names
                                                          for c in contacts)
                if len(self.stats.contacts) < 20:
                    self.stats.contacts.extend(contacts[: 20 - len(self.stats.contacts)])
        if colliding and self.guard:
            self._reset(now_ns)  # refuse the frame: hold the last one shown
        else:
            self._shown_q, self._shown_distance = q, distance
        if self.queue.pending(now_ns) == 0 and self._cmd.direction != 0 and self.flow == Flow.PLAY:
            # ran dry while the user wants to move: flow C
            self.stats.starvations += 1
            self._reset(now_ns)
        self.stats.frames_shown += 1
        return ShownFrame(now_ns, self._shown_q.copy(), self._shown_distance, self.flow,
                          self.queue.pending(now_ns), colliding)

    # -- flow A ----------------------------------------------------------------------------
    def want_plan(self, now_ns: int) -> SegmentRequest | None:
        if self._outstanding is not None or self._cmd.direction == 0:
            return None
        if self._retry_at_ns is not None and now_ns < self._retry_at_ns:
            return None
        if self._waiting_for is not None:
            name, horizon_ns = self._waiting_for
            track = next((t for t in self.others if t.name == name), None)
            if track is not None and len(track.times_s) > 1 and now_ns <= horizon_ns \
                    and _horizon_ns(track) <= horizon_ns:
                return None   # the one with the right of way has not committed further yet
            self._waiting_for = None
        due = self._needs_plan or self._retry_at_ns is not None or self._consumed_since_request > 1
        if not due:
            return None
        if self.flow == Flow.RESET and self.queue.pending(now_ns) == 0 and self.queue.tail.time_ns < now_ns:
            self.queue.reset(now_ns, self._shown_q, self._shown_distance)
        tail = self.queue.tail
        if self._boost and tail.distance > self._boost_until_m:
            self._boost = 0
        depth = self.queue.size + self.lookahead_frames + self._boost
        times = np.array([(tail.time_ns + i * self.interval_ns) / NS for i in range(depth + 1)])
        self._segment += 1
        req = SegmentRequest(self._segment, tail.q.copy(), tail.distance, times, self._cmd, self.lane,
                             tuple(self.others))
        self._outstanding = req
        self._consumed_since_request = 0
        self._needs_plan = False
        self.stats.requests += 1
        if self.flow != Flow.RESET:
            self.flow = Flow.PLAN if self.queue.pending(now_ns) == 0 else self.flow
        return req

    def _reset(self, now_ns: int) -> None:
        self.queue.reset(now_ns, self._shown_q, self._shown_distance)
        self._outstanding = None
        self._retry_at_ns = None
        self._needs_plan = True
        self.flow = Flow.RESET
        self.stats.resets += 1
