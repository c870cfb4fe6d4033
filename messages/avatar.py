"""The avatar pipeline's messages and topics (input, planners, playback, renderer).

Configurations are full vectors over the skeleton's DOFs (``Skeleton.dof_names``:
root x, z, yaw; waist; left arm; right arm; legs), float64; times are integer
nanoseconds; distances metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.messages.codec import Message
from ctroad.messages.topics import topic


@dataclass
class SceneInfo(Message, type_name="ctroad/SceneInfo", version=1):
    """The scene a run uses, as its file's text, so a log alone can be re-rendered."""

    name: str
    path: str
    text: str
    queue_size: int
    seed: int
    planner: str
    params_json: str
    out_dir: str               # where this run's outputs go


@dataclass
class Cmd(Message, type_name="ctroad/Cmd", version=1):
    """The user's command. speed: fraction of walking speed (-1..1); turn: rad/s.
    stuck_times / backing_off: the pass-test driver's own state (0 / False otherwise)."""

    stamp_ns: int
    speed: float
    turn: float
    source: str
    stuck_times: int = 0
    backing_off: bool = False


@dataclass
class PlanRequest(Message, type_name="ctroad/PlanRequest", version=2):
    """Flow A: plan key frames 1..n after `start` (key frame 0 at times_ns[0]).
    deadline_ns: the wall clock (``time.time_ns()``) by which playback needs the answer
    (0: none, a lockstep run: planners then stop by their work budget only)."""

    segment: int
    stamp_ns: int
    start: np.ndarray          # (D,)
    start_distance: float
    times_ns: np.ndarray       # (n+1,) int64
    speed: float
    turn: float
    lane_origin: np.ndarray    # (2,) x, z
    lane_yaw: float
    deadline_ns: int = 0


@dataclass
class RootPlan(Message, type_name="ctroad/RootPlan", version=2):
    """The global planner's answer: the root path at the request's key-frame times,
    with the request repeated (its deadline included) so each local planner needs this
    message only."""

    segment: int
    success: bool
    start: np.ndarray          # (D,)
    times_ns: np.ndarray       # (n+1,)
    poses: np.ndarray          # (n+1, 3) x, z, yaw (empty on failure)
    distances: np.ndarray      # (n+1,)
    checks: int
    reason: str
    deadline_ns: int = 0


@dataclass
class GroupPlan(Message, type_name="ctroad/GroupPlan", version=2):
    """One local group's answer for a segment. attempt: which of the waist's answers
    to this segment it belongs to (the waist is planned again when an arm finds no path
    under it); reached: the deepest key frame the planner's paths reached; partial: an
    anytime prefix (fewer key frames than asked for)."""

    segment: int
    group: str
    planner: str
    success: bool
    keyframes: np.ndarray      # (m, dof) key frames 1..m (empty on failure)
    expanded: int
    checks: int
    added: int
    elapsed_s: float
    budget_exhausted: bool
    reason: str
    attempt: int = 0
    reached: int = 0
    partial: bool = False


@dataclass
class AvatarState(Message, type_name="ctroad/AvatarState", version=1):
    """What playback shows, every frame."""

    stamp_ns: int
    q: np.ndarray              # (D,) shown configuration, legs included
    distance: float
    progress: float            # along the scene's heading (m)
    flow: str                  # "plan" | "play" | "reset"
    queue_length: int
    colliding: bool            # the sampled configuration collided
    collisions_shown: int
    starvations: int


@dataclass
class RunSummary(Message, type_name="ctroad/RunSummary", version=1):
    """The run's summary (the keys of `ctroad run`), as JSON text, when it ends."""

    stamp_ns: int
    json: str


@dataclass
class RenderedFrame(Message, type_name="ctroad/RenderedFrame", version=1):
    """One live picture from the renderer, JPEG-encoded, with what it shows."""

    stamp_ns: int              # the /avatar/state it shows
    width: int
    height: int
    jpeg: bytes
    flow: str
    queue_length: int
    colliding: bool


SCENE = topic("/scene", SceneInfo, latched=True, doc="the run's scene and settings (latched)")
CMD = topic("/cmd", Cmd, doc="the user's command")
PLAN_REQUEST = topic("/plan/request", PlanRequest, doc="playback asks for a segment (flow A)")
PLAN_ROOT = topic("/plan/root", RootPlan, doc="the global planner's root path")
PLAN_WAIST = topic("/plan/waist", GroupPlan, doc="the waist's key frames")
PLAN_HL = topic("/plan/hl", GroupPlan, doc="the left arm's key frames")
PLAN_HR = topic("/plan/hr", GroupPlan, doc="the right arm's key frames")
AVATAR_STATE = topic("/avatar/state", AvatarState, doc="what playback shows, every frame")
RENDER_FRAME = topic("/render/frame", RenderedFrame, doc="the renderer's live pictures (JPEG)")
RUN_SUMMARY = topic("/run/summary", RunSummary, latched=True, doc="the run's summary when it ends")

GROUP_TOPICS = {"waist": PLAN_WAIST, "hl": PLAN_HL, "hr": PLAN_HR}
