"""The session's values as messages and back: the only place that knows both.

Nodes and ``bag rerun`` translate at their edges with these, so a request, a root
path or a group's answer means the same whether it was passed in process or
travelled over the bus (and was recorded)."""
from __future__ import annotations

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.collision.others import Track
from ctroad.messages import avatar as msg
from ctroad.planning.base import PlanResult, PlanStats
from ctroad.planning.global_planner import Command, Lane, RootPlan
from ctroad.planning.segment import SegmentRequest
from ctroad.runtime.refusals import MessageRefused
from ctroad.scene.route import Route, RouteError
from ctroad.session.protocol import RootAnswer
from ctroad.units import NS


def _configuration(start: np.ndarray, skeleton: Skeleton | None, what: str) -> np.ndarray:
    """A received configuration vector, refused when it is not the skeleton's length
    (the codec has checked its type, finiteness and bounds already)."""
    if skeleton is not None and len(start) != len(skeleton.dof_index):
        raise MessageRefused(f"{what} of the wrong length",
                             f"{len(start)} values, the skeleton has {len(skeleton.dof_index)} DOFs")
    return np.asarray(start, float)


def track_message(track: Track, after_ns: int, final: bool = False) -> msg.AvatarTrack:
    """An avatar's track, sent after its frame at `after_ns` (-1: before the first)."""
    return msg.AvatarTrack(track.name, int(after_ns), np.asarray(track.times_s, float), np.asarray(track.q, float),
                           np.asarray(track.distances, float), bool(final))


def track_from_message(m: msg.AvatarTrack, skeleton: Skeleton | None = None) -> Track:
    """Raises MessageRefused (with a skeleton): configurations of the wrong width."""
    if skeleton is not None and m.q.shape[1] != len(skeleton.dof_index):
        raise MessageRefused("a track of the wrong width",
                             f"{m.q.shape[1]} values a row, the skeleton has {len(skeleton.dof_index)} DOFs")
    return Track(m.name, np.asarray(m.times_s, float), np.asarray(m.q, float), np.asarray(m.distances, float))


def _tracks(others: list[msg.AvatarTrack], skeleton: Skeleton | None) -> tuple[Track, ...]:
    return tuple(track_from_message(t, skeleton) for t in others)


def request_message(req: SegmentRequest, stamp_ns: int, deadline_ns: int = 0) -> msg.PlanRequest:
    route = req.lane.route
    return msg.PlanRequest(req.segment_id, stamp_ns, req.start, req.start_distance,
                           np.round(req.times_s * NS).astype(np.int64), req.command.speed, req.command.turn,
                           np.asarray(req.lane.origin, float), float(req.lane.yaw), int(deadline_ns),
                           np.zeros((0, 2)) if route is None else route.points.copy(),
                           0.0 if route is None else route.radius,
                           [track_message(t, stamp_ns) for t in req.others])


def _lane(m: msg.PlanRequest) -> Lane:
    """Raises MessageRefused: route points that do not make a route."""
    route = None
    if len(m.lane_route):
        try:
            route = Route(np.asarray(m.lane_route, float), m.lane_turn_radius, start_yaw=m.lane_yaw)
        except RouteError as exc:
            raise MessageRefused("a lane route that is not a route", f"point {exc.index}: {exc}") from None
    return Lane(np.asarray(m.lane_origin, float), m.lane_yaw, route)


def request_from_message(m: msg.PlanRequest, skeleton: Skeleton | None = None) -> SegmentRequest:
    """Raises MessageRefused: a start or another avatar's track of the wrong length
    (with a skeleton), a lane route that is not a route."""
    return SegmentRequest(m.segment, _configuration(m.start, skeleton, "start"), m.start_distance,
                          np.asarray(m.times_ns, dtype=np.int64) / NS, Command(m.speed, m.turn), _lane(m),
                          _tracks(m.others, skeleton))


def root_message(req: msg.PlanRequest, plan: RootPlan) -> msg.RootPlan:
    """The root's answer, with the request's start and times repeated (so each local
    planner needs this message only)."""
    return msg.RootPlan(req.segment, plan.success, np.asarray(req.start, float), np.asarray(req.times_ns, np.int64),
                        plan.poses if plan.success else np.zeros((0, 3)),
                        plan.distances if plan.success else np.zeros(0), plan.checks, plan.reason, req.deadline_ns,
                        list(req.others), float(plan.elapsed_s))


def refused_root(req: msg.PlanRequest, reason: str) -> msg.RootPlan:
    """The failed answer to a request the global planner refused to plan (so playback
    tries again, and a lockstep run does not wait for it): without the request's other
    avatars' tracks, which made it too dear."""
    return msg.RootPlan(req.segment, False, np.asarray(req.start, float), np.asarray(req.times_ns, np.int64),
                        np.zeros((0, 3)), np.zeros(0), 0, reason, req.deadline_ns)


def refused_group(segment: int, group: str, planner: str, dof: int, reason: str, attempt: int = 0) -> msg.GroupPlan:
    """A local group's failed answer to a segment it refused to plan."""
    return group_message(segment, group, planner, PlanResult(False, None, PlanStats(), reason), dof, attempt)


def root_from_message(m: msg.RootPlan, skeleton: Skeleton | None = None) -> RootAnswer:
    """Raises MessageRefused (with a skeleton): a start of the wrong length."""
    plan = RootPlan(m.success, np.asarray(m.poses, float), np.asarray(m.distances, float), m.reason, m.checks,
                    m.elapsed_s)
    return RootAnswer(m.segment, _configuration(m.start, skeleton, "start"),
                      np.asarray(m.times_ns, dtype=np.int64) / NS, plan, m.deadline_ns, _tracks(m.others, skeleton))


def group_message(segment: int, group: str, planner: str, result: PlanResult, dof: int,
                  attempt: int = 0) -> msg.GroupPlan:
    s = result.stats
    frames = result.keyframes if result.success else np.zeros((0, dof))
    return msg.GroupPlan(segment, group, planner, result.success, np.asarray(frames, np.float64), s.expanded,
                         s.checks, s.added, s.elapsed_s, s.budget_exhausted, result.reason, attempt, s.reached,
                         result.partial, int(s.started_ns))


def group_from_message(m: msg.GroupPlan, skeleton: Skeleton | None = None) -> PlanResult:
    """Raises MessageRefused (with a skeleton): key frames of another width than the
    group's DOFs."""
    if skeleton is not None and m.success and m.keyframes.shape[1] != len(skeleton.groups[m.group]):
        raise MessageRefused(f"{m.group} key frames of the wrong width",
                             f"{m.keyframes.shape[1]} columns, the group has {len(skeleton.groups[m.group])} DOFs")
    stats = PlanStats(m.expanded, m.checks, m.added, m.elapsed_s, m.budget_exhausted, m.reached, m.started_ns)
    return PlanResult(m.success, np.asarray(m.keyframes, float) if m.success else None, stats, m.reason, m.partial)
