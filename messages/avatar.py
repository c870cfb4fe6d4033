"""The avatar pipeline's messages and topics (input, planners, playback, renderer).

Configurations are full vectors over the skeleton's DOFs (``Skeleton.dof_names``:
root x, z, yaw; waist; left arm; right arm; legs), float64; times are integer
nanoseconds; distances metres.

Every field states the values it may take (:mod:`ctroad.messages.constraints`), so a
well-typed but impossible value (a NaN yaw, a speed of 1e308, a request of 100 000 key
frames, a 2-D time axis) is refused by the codec before any node sees it. The limits
are far beyond any legitimate run and bound the work one message can cause.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from ctroad.messages.codec import Message
from ctroad.messages.constraints import INT64_MAX, Array, MaxLen, OneOf, Range
from ctroad.messages.topics import topic

#: Key frames one request may ask for (times_ns holds one more). queue_size goes up to
#: 1000 and the search's look-ahead adds a few; keep this above their sum.
MAX_KEY_FRAMES = 1100
#: Entries of a configuration vector (the avatar has 13 planned DOFs plus its legs).
MAX_DOF = 256
#: Columns of one group's key frames.
MAX_GROUP_DOF = 64
#: Positions (m), distances walked (m) and angles (rad) beyond this are not a walk.
MAX_COORD = 1e6
#: The user's turn rate (rad/s): a full turn per second is far beyond walking.
MAX_TURN = 2 * math.pi
#: Moving obstacles one message may place.
MAX_OBSTACLES = 4096
#: Points of a route a request's lane may carry (the start included).
MAX_ROUTE_POINTS = 256
#: Texts that carry a file (the scene file, the summary's JSON), characters.
MAX_TEXT = 4 * 1024 * 1024
MAX_NAME = 4096
#: Other avatars one request may carry the tracks of.
MAX_AVATARS = 64

Stamp = Annotated[int, Range(0, INT64_MAX)]
Count = Annotated[int, Range(0, INT64_MAX)]
Coord = Annotated[float, Range(-MAX_COORD, MAX_COORD)]
Speed = Annotated[float, Range(-1.0, 1.0)]
Turn = Annotated[float, Range(-MAX_TURN, MAX_TURN)]
Name = Annotated[str, MaxLen(MAX_NAME)]
FlowName = Annotated[str, OneOf("plan", "play", "reset")]
GroupName = Annotated[str, OneOf("waist", "hl", "hr")]
Config = Annotated[np.ndarray, Array("float64", [(1, MAX_DOF)], bound=MAX_COORD)]
Times = Annotated[np.ndarray, Array("int64", [(2, MAX_KEY_FRAMES + 1)], increasing=True)]


@dataclass
class SceneInfo(Message, type_name="ctroad/SceneInfo", version=1):
    """The scene a run uses, as its file's text, so a log alone can be re-rendered."""

    name: Name
    path: Name
    text: Annotated[str, MaxLen(MAX_TEXT)]
    queue_size: Annotated[int, Range(1, MAX_KEY_FRAMES)]
    seed: Count
    planner: Name
    params_json: Annotated[str, MaxLen(MAX_TEXT)]
    out_dir: Name              # where this run's outputs go


@dataclass
class Cmd(Message, type_name="ctroad/Cmd", version=1):
    """The user's command. speed: fraction of walking speed (-1..1); turn: rad/s.
    stuck_times / backing_off: the pass-test driver's own state (0 / False otherwise)."""

    stamp_ns: Stamp
    speed: Speed
    turn: Turn
    source: Name
    stuck_times: Count = 0
    backing_off: bool = False


@dataclass
class AvatarTrack(Message, type_name="ctroad/AvatarTrack", version=1):
    """An avatar's committed near future, in a scene with several
    (:class:`ctroad.collision.others.Track`): its shown configuration at times_s[0], then
    its queue's key frames (the joints move linearly between them; after the last it
    stands); distances walked (the legs follow them). after_ns: the frame it was sent
    after (-1: before the first); final: its run has ended, it stands here from now on."""

    name: Name
    after_ns: Annotated[int, Range(-1, INT64_MAX)]
    times_s: Annotated[np.ndarray, Array("float64", [(1, MAX_KEY_FRAMES + 1)], bound=MAX_COORD, increasing=True)]
    q: Annotated[np.ndarray, Array("float64", [(1, MAX_KEY_FRAMES + 1), (1, MAX_DOF)], bound=MAX_COORD)]
    distances: Annotated[np.ndarray, Array("float64", [(1, MAX_KEY_FRAMES + 1)], bound=MAX_COORD)]
    final: bool = False

    def inconsistency(self) -> str | None:
        if not len(self.times_s) == len(self.q) == len(self.distances):
            return (f"a track has one configuration and distance per time: {len(self.times_s)} times, "
                    f"{len(self.q)} configurations, {len(self.distances)} distances")
        return None


Tracks = Annotated[list[AvatarTrack], MaxLen(MAX_AVATARS)]

#: Of the work one planning request may cause, what its type cannot bound alone: the
#: rows of the other avatars' tracks it carries times the body parts of each. A planner
#: turns every row into :data:`~ctroad.collision.others.SAMPLES_PER_INTERVAL` poses of
#: every part of that avatar (and as many again for where it is expected to go), its
#: memory and time in proportion (docs/runtime.md): the most avatars a request may
#: carry (64) with queues of 15 key frames (16 rows) of 15 parts each is 15,360.
MAX_OTHER_PART_ROWS = 16_384


@dataclass(frozen=True)
class RequestCost:
    """What one planning request asks of a planner, known from the message alone,
    before any of it is done (the cost model of :class:`PlanRequest` and of the
    :class:`RootPlan` that repeats it).

    span_s: the time its key frames span, s; key_frames: how many it asks for;
    other_rows: the rows of the other avatars' tracks it carries."""

    span_s: float
    key_frames: int
    other_rows: int

    @classmethod
    def of(cls, times_ns: np.ndarray, others: list[AvatarTrack]) -> "RequestCost":
        return cls((int(times_ns[-1]) - int(times_ns[0])) / 1e9, len(times_ns) - 1, sum(len(t.q) for t in others))

    def refusal(self, horizon_s: float, parts: int, max_part_rows: int = MAX_OTHER_PART_ROWS
                ) -> tuple[str, str] | None:
        """Why a planner whose horizon is `horizon_s` (s) and whose other avatars have
        `parts` body parts each cannot afford this request, as (kind, detail) for its
        refusal count; None when it can."""
        if self.span_s > horizon_s:
            return ("key frames beyond the planner's horizon",
                    f"{self.key_frames} key frames over {self.span_s:.6g} s, the horizon is {horizon_s:g} s")
        if self.other_rows * parts > max_part_rows:
            return ("other avatars' tracks beyond what one request may cost",
                    f"{self.other_rows} track rows x {parts} body parts = {self.other_rows * parts}, "
                    f"at most {max_part_rows}")
        return None


def planning_horizon_s(t_interval_s: float) -> float:
    """How far ahead (s) a planner with key frames `t_interval_s` apart plans at most:
    :data:`MAX_KEY_FRAMES` of them (a request's times are that far apart: playback asks
    for the key frames after its queue's last)."""
    return MAX_KEY_FRAMES * t_interval_s


@dataclass
class PlanRequest(Message, type_name="ctroad/PlanRequest", version=4):
    """Flow A: plan key frames 1..n after `start` (key frame 0 at times_ns[0]).
    deadline_ns: the wall clock (``time.time_ns()``) by which playback needs the answer
    (0: none, a lockstep run: planners then stop by their work budget only).
    lane_route / lane_turn_radius: the lane is the route through these points (the
    start included), corners of that radius; none (0 rows): the straight lane. others: the
    other avatars' tracks to plan around (a scene with several)."""

    segment: Count
    stamp_ns: Stamp
    start: Config              # (D,)
    start_distance: Coord
    times_ns: Times            # (n+1,) int64, increasing
    speed: Speed
    turn: Turn
    lane_origin: Annotated[np.ndarray, Array("float64", [2], bound=MAX_COORD)]   # (2,) x, z
    lane_yaw: Coord
    deadline_ns: Stamp = 0
    lane_route: Annotated[np.ndarray, Array("float64", [(0, MAX_ROUTE_POINTS), 2], bound=MAX_COORD)] = \
        field(default_factory=lambda: np.zeros((0, 2)))
    lane_turn_radius: Annotated[float, Range(0.0, MAX_COORD)] = 0.0
    others: Tracks = field(default_factory=list)

    @classmethod
    def upgrade(cls, version: int, fields: dict) -> dict | None:
        """Version 2 (logs written before routes) had straight lanes only; versions 2
        and 3, one avatar."""
        if version == 2:
            fields = {**fields, "lane_route": np.zeros((0, 2)), "lane_turn_radius": 0.0}
        if version in (2, 3):
            return {**fields, "others": []}
        return None

    def cost(self) -> RequestCost:
        return RequestCost.of(self.times_ns, self.others)

    def inconsistency(self) -> str | None:
        if len(self.lane_route) == 1:
            return "a route has the start and at least one more point"
        if len(self.lane_route) and self.lane_turn_radius <= 0:
            return "a route's corners need a positive lane_turn_radius"
        return None


@dataclass
class RootPlan(Message, type_name="ctroad/RootPlan", version=4):
    """The global planner's answer: the root path at the request's key-frame times,
    with the request repeated (its deadline and the other avatars' tracks included) so
    each local planner needs this message only. elapsed_s: the global planner's own
    time on it (0: not known, a log of an older build)."""

    segment: Count
    success: bool
    start: Config              # (D,)
    times_ns: Times            # (n+1,)
    poses: Annotated[np.ndarray, Array("float64", [(0, MAX_KEY_FRAMES + 1), 3], bound=MAX_COORD)]
    # (n+1, 3) x, z, yaw (empty on failure)
    distances: Annotated[np.ndarray, Array("float64", [(0, MAX_KEY_FRAMES + 1)], bound=MAX_COORD)]  # (n+1,)
    checks: Count
    reason: Name
    deadline_ns: Stamp = 0
    others: Tracks = field(default_factory=list)
    elapsed_s: Annotated[float, Range(0.0, MAX_COORD)] = 0.0

    @classmethod
    def upgrade(cls, version: int, fields: dict) -> dict | None:
        """Version 2: one avatar; versions 2 and 3: no elapsed time."""
        if version == 2:
            fields = {**fields, "others": []}
        return {**fields, "elapsed_s": 0.0} if version in (2, 3) else None

    def cost(self) -> RequestCost:
        """The request's cost (this answer carries its times and tracks on)."""
        return RequestCost.of(self.times_ns, self.others)

    def inconsistency(self) -> str | None:
        rows = {len(self.poses), len(self.distances)}
        if self.success and rows != {len(self.times_ns)}:
            return (f"a successful plan has one pose and distance per key-frame time: {len(self.times_ns)} "
                    f"times, {len(self.poses)} poses, {len(self.distances)} distances")
        return None


@dataclass
class GroupPlan(Message, type_name="ctroad/GroupPlan", version=3):
    """One local group's answer for a segment. attempt: which of the waist's answers
    to this segment it belongs to (the waist is planned again when an arm finds no path
    under it); reached: the deepest key frame the planner's paths reached; partial: an
    anytime prefix (fewer key frames than asked for); started_ns: the wall clock
    (``time.time_ns()``) when the planner began the call, so a late answer's time can be
    followed from process to process (0: not known, a log of an older build)."""

    segment: Count
    group: GroupName
    planner: Name
    success: bool
    keyframes: Annotated[np.ndarray, Array("float64", [(0, MAX_KEY_FRAMES), (1, MAX_GROUP_DOF)],
                                           bound=MAX_COORD)]   # (m, dof) key frames 1..m (empty on failure)
    expanded: Count
    checks: Count
    added: Count
    elapsed_s: Annotated[float, Range(0.0, MAX_COORD)]
    budget_exhausted: bool
    reason: Name
    attempt: Annotated[int, Range(0, 64)] = 0
    reached: Annotated[int, Range(0, MAX_KEY_FRAMES)] = 0
    partial: bool = False
    started_ns: Stamp = 0

    @classmethod
    def upgrade(cls, version: int, fields: dict) -> dict | None:
        """Version 2: no start time."""
        return {**fields, "started_ns": 0} if version == 2 else None

    def inconsistency(self) -> str | None:
        if self.success and len(self.keyframes) == 0:
            return "a successful plan has at least one key frame"
        return None


@dataclass
class ObstaclePose(Message, type_name="ctroad/ObstaclePose", version=1):
    """One moving obstacle's pose (4, 4) in the world."""

    name: Name
    pose: Annotated[np.ndarray, Array("float64", [4, 4], bound=MAX_COORD)]


@dataclass
class ObstaclePoses(Message, type_name="ctroad/ObstaclePoses", version=1):
    """Where the scene's moving obstacles are at a shown frame (published with each
    /avatar/state of a scene where something moves)."""

    stamp_ns: Stamp
    obstacles: Annotated[list[ObstaclePose], MaxLen(MAX_OBSTACLES)]


@dataclass
class AvatarState(Message, type_name="ctroad/AvatarState", version=1):
    """What playback shows, every frame."""

    stamp_ns: Stamp
    q: Config                  # (D,) shown configuration, legs included
    distance: Coord
    progress: Coord            # along the scene's heading (m)
    flow: FlowName             # "plan" | "play" | "reset"
    queue_length: Annotated[int, Range(0, MAX_KEY_FRAMES)]
    colliding: bool            # the sampled configuration collided
    collisions_shown: Count
    starvations: Count


@dataclass
class RunSummary(Message, type_name="ctroad/RunSummary", version=1):
    """The run's summary (the keys of `ctroad run`), as JSON text, when it ends."""

    stamp_ns: Stamp
    json: Annotated[str, MaxLen(MAX_TEXT)]


@dataclass
class RenderedFrame(Message, type_name="ctroad/RenderedFrame", version=1):
    """One live picture from the renderer, JPEG-encoded, with what it shows."""

    stamp_ns: Stamp            # the /avatar/state it shows
    width: Annotated[int, Range(1, 16384)]
    height: Annotated[int, Range(1, 16384)]
    jpeg: Annotated[bytes, MaxLen(32 * 1024 * 1024)]
    flow: FlowName
    queue_length: Annotated[int, Range(0, MAX_KEY_FRAMES)]
    colliding: bool


SCENE = topic("/scene", SceneInfo, latched=True, doc="the run's scene and settings (latched)")
CMD = topic("/cmd", Cmd, doc="the user's command")
PLAN_REQUEST = topic("/plan/request", PlanRequest, doc="playback asks for a segment (flow A)")
PLAN_ROOT = topic("/plan/root", RootPlan, doc="the global planner's root path")
PLAN_WAIST = topic("/plan/waist", GroupPlan, doc="the waist's key frames")
PLAN_HL = topic("/plan/hl", GroupPlan, doc="the left arm's key frames")
PLAN_HR = topic("/plan/hr", GroupPlan, doc="the right arm's key frames")
AVATAR_STATE = topic("/avatar/state", AvatarState, doc="what playback shows, every frame")
OBSTACLE_POSES = topic("/scene/obstacles", ObstaclePoses, doc="where the moving obstacles are, every frame")
RENDER_FRAME = topic("/render/frame", RenderedFrame, doc="the renderer's live pictures (JPEG)")
RUN_SUMMARY = topic("/run/summary", RunSummary, latched=True, doc="the run's summary when it ends")
AVATAR_TRACKS = topic("/avatars/track", AvatarTrack, shared=True,
                      doc="several avatars: each one's committed near future, after every frame")
AVATAR_SUMMARIES = topic("/avatars/summary", RunSummary, shared=True,
                         doc="several avatars: each one's summary when its run ends")

GROUP_TOPICS = {"waist": PLAN_WAIST, "hl": PLAN_HL, "hr": PLAN_HR}
