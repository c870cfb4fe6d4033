"""The session's values as messages and back: the only place that knows both.

Nodes and ``bag rerun`` translate at their edges with these, so a request, a root
path or a group's answer means the same whether it was passed in process or
travelled over the bus (and was recorded)."""
from __future__ import annotations

import numpy as np

from ctroad.messages import avatar as msg
from ctroad.planning.base import PlanResult, PlanStats
from ctroad.planning.global_planner import Command, Lane, RootPlan
from ctroad.planning.segment import SegmentRequest
from ctroad.session.protocol import RootAnswer
from ctroad.units import NS


def request_message(req: SegmentRequest, stamp_ns: int, deadline_ns: int = 0) -> msg.PlanRequest:
    return msg.PlanRequest(req.segment_id, stamp_ns, req.start, req.start_distance,
                           np.round(req.times_s * NS).astype(np.int64), req.command.speed, req.command.turn,
                           np.asarray(req.lane.origin, float), float(req.lane.yaw), int(deadline_ns))


def request_from_message(m: msg.PlanRequest) -> SegmentRequest:
    return SegmentRequest(m.segment, np.asarray(m.start, float), m.start_distance,
                          np.asarray(m.times_ns, dtype=np.int64) / NS, Command(m.speed, m.turn),
                          Lane(np.asarray(m.lane_origin, float), m.lane_yaw))


def root_message(req: msg.PlanRequest, plan: RootPlan) -> msg.RootPlan:
    """The root's answer, with the request's start and times repeated (so each local
    planner needs this message only)."""
    return msg.RootPlan(req.segment, plan.success, np.asarray(req.start, float), np.asarray(req.times_ns, np.int64),
                        plan.poses if plan.success else np.zeros((0, 3)),
                        plan.distances if plan.success else np.zeros(0), plan.checks, plan.reason, req.deadline_ns)


def root_from_message(m: msg.RootPlan) -> RootAnswer:
    plan = RootPlan(m.success, np.asarray(m.poses, float), np.asarray(m.distances, float), m.reason, m.checks)
    return RootAnswer(m.segment, np.asarray(m.start, float), np.asarray(m.times_ns, dtype=np.int64) / NS, plan,
                      m.deadline_ns)


def group_message(segment: int, group: str, planner: str, result: PlanResult, dof: int,
                  attempt: int = 0) -> msg.GroupPlan:
    s = result.stats
    frames = result.keyframes if result.success else np.zeros((0, dof))
    return msg.GroupPlan(segment, group, planner, result.success, np.asarray(frames, np.float64), s.expanded,
                         s.checks, s.added, s.elapsed_s, s.budget_exhausted, result.reason, attempt, s.reached,
                         result.partial)


def group_from_message(m: msg.GroupPlan) -> PlanResult:
    stats = PlanStats(m.expanded, m.checks, m.added, m.elapsed_s, m.budget_exhausted, m.reached)
    return PlanResult(m.success, np.asarray(m.keyframes, float) if m.success else None, stats, m.reason, m.partial)
