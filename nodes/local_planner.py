"""local_planner: one body group's C-T roadmap search (or another planner, by name).

One program, one process per group. The segment protocol
(:mod:`ctroad.session.protocol`) decides when a call is ready: the waist plans on
/plan/root; an arm waits for the waist's answer for the same segment (the paper's
decoupled order), then plans on top of it; when an arm finds no path under it, the
waist (which hears the arms' answers) plans the segment again, avoiding what the arm
could not get past, and the arms plan on that new answer. Answers go to
/plan/<group>, success or failure, with statistics. In a wall-clock run each call
answers by its share of the request's deadline (an anytime prefix if need be).

What a message may cost is bounded before any planning: a root whose request costs
more than one may (``RootPlan.cost``, the global planner's own rule) is refused,
counted and answered with a failure; an answer for a segment this planner has no root
for (unknown, or expired: older than the newest) is refused at once, and nothing of
it is kept.

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

from ctroad.collision.swept import sweeper
from ctroad.messages.avatar import (GROUP_TOPICS, PLAN_HL, PLAN_HR, PLAN_ROOT, PLAN_WAIST, GroupPlan, RootPlan,
                                    planning_horizon_s)
from ctroad.planning import registry
from ctroad.planning.segment import GroupPlanner
from ctroad.runtime.collector import collection_deferred
from ctroad.runtime.node import MessageRefused, Node, run_node
from ctroad.runtime.parameters import Param, Parameters
from ctroad.session import parameters as run_params
from ctroad.session.protocol import WAIST_ATTEMPTS, GroupCall, GroupInbox, WaistRetry, plan_group
from ctroad.session.wire import group_from_message, group_message, refused_group, root_from_message


class LocalPlannerNode(Node):
    PARAMETERS = Parameters(
        run_params.SCENE, run_params.AVATAR, Param("group", choices=tuple(GROUP_TOPICS), doc="waist, hl or hr"),
        run_params.PLANNER, run_params.SEED, run_params.PARAMS, run_params.SKELETON,
        rules=(run_params.avatar_in_scene, run_params.skeleton_in_scene),
    )

    def setup(self) -> None:
        self.group = self.param("group")
        world = run_params.node_world(self)
        self.planner_name = self.param("planner")
        self.core = GroupPlanner(self.group, world.checker, world.params, registry.create(self.planner_name),
                                 seed=self.param("seed"), library=world.library, yields_to=world.yields_to)
        self.skeleton = world.skeleton
        self.dof = len(world.skeleton.groups[self.group])
        self.horizon_s = planning_horizon_s(world.params.t_interval_s)
        self.parts = len(sweeper(world.skeleton).parts)   # another avatar's moving bodies
        world.checker.warm_up()   # compiled kernels load now, before the graph starts, not in the first call
        self.inbox = GroupInbox(self.group)
        self.retry = WaistRetry() if self.group == "waist" else None
        self.out = self.publisher(GROUP_TOPICS[self.group])
        self.subscribe(PLAN_ROOT, self.on_root)
        if self.group == "waist":
            self.subscribe(PLAN_HL, self.on_arm)
            self.subscribe(PLAN_HR, self.on_arm)
        else:
            self.subscribe(PLAN_WAIST, self.on_waist)

    def on_root(self, msg: RootPlan) -> None:
        refused = msg.cost().refusal(self.horizon_s, self.parts) if msg.success else None
        if refused is not None:
            kind, detail = refused
            self.refusals.add(self.wire_name(PLAN_ROOT), kind, detail)
            self.out.publish(refused_group(msg.segment, self.group, self.planner_name, self.dof, f"refused: {kind}"))
            return
        for call in self.inbox.add_root(root_from_message(msg, self.skeleton)):
            self._plan(call)

    def on_waist(self, msg: GroupPlan) -> None:
        _known(msg, self.inbox.unknown(msg.segment))
        for call in self.inbox.add_waist(msg.segment, msg.attempt, group_from_message(msg, self.skeleton)):
            self._plan(call)

    def on_arm(self, msg: GroupPlan) -> None:
        _known(msg, None if self.retry.knows(msg.segment, msg.attempt) else "unknown")
        call = self.retry.add_arm(msg.segment, msg.group, msg.attempt, group_from_message(msg, self.skeleton))
        if call is not None:
            self._plan(call)

    def _plan(self, call: GroupCall) -> None:
        if call.n > len(call.root.times_s) - 1:
            raise MessageRefused("waist key frames beyond the root's",
                                 f"{call.n} key frames on a root of {len(call.root.times_s) - 1}")
        with collection_deferred:   # the collector's passes after the answer is out (ctroad.runtime.collector)
            result = plan_group(self.core, call)
            if self.retry is not None:
                self.retry.add_own(call, result)
            self.out.publish(group_message(call.segment, self.group, self.planner_name, result, self.dof,
                                           call.attempt))


def _known(msg: GroupPlan, why: str | None) -> None:
    """Refuse `msg` when it answers an attempt the waist never makes, or a segment
    `why` says has nothing here to go with ("unknown", "expired")."""
    if msg.attempt >= WAIST_ATTEMPTS:
        raise MessageRefused("an attempt the waist never makes",
                             f"attempt {msg.attempt}, the waist plans a segment at most {WAIST_ATTEMPTS} times")
    if why is not None:
        raise MessageRefused(f"an answer for an {why} segment", f"segment {msg.segment}, attempt {msg.attempt}")


def main() -> None:
    run_node(LocalPlannerNode, "local_planner")


if __name__ == "__main__":
    main()
