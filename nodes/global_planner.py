"""global_planner: /plan/request -> /plan/root (the torso's path, timed at walking speed).

Parameters: scene (A-D or a file), params (JSON text of parameter overrides, "").
"""
from __future__ import annotations

import numpy as np

from ctroad.messages.avatar import PLAN_REQUEST, PLAN_ROOT, PlanRequest, RootPlan
from ctroad.planning.global_planner import Command, GlobalPlanner, Lane
from ctroad.runtime.node import Node, run_node
from ctroad.sim.world import World

NS = 1e9


class GlobalPlannerNode(Node):
    def setup(self) -> None:
        world = World.build(self.param("scene"), self.param("params", ""))
        self.planner = GlobalPlanner(world.checker, world.params)
        self.root = world.skeleton.group_slice("root")
        self.out = self.publisher(PLAN_ROOT)
        self.subscribe(PLAN_REQUEST, self.on_request)

    def on_request(self, req: PlanRequest) -> None:
        times_s = np.asarray(req.times_ns, dtype=np.int64) / NS
        plan = self.planner.plan(np.asarray(req.start)[self.root], req.start_distance,
                                 Lane(np.asarray(req.lane_origin, float), req.lane_yaw),
                                 Command(req.speed, req.turn), times_s)
        empty = np.zeros((0, 3))
        self.out.publish(RootPlan(
            req.segment, plan.success, np.asarray(req.start, float), np.asarray(req.times_ns, np.int64),
            plan.poses if plan.success else empty,
            plan.distances if plan.success else np.zeros(0), plan.checks, plan.reason))


def main() -> None:
    run_node(GlobalPlannerNode, "global_planner")


if __name__ == "__main__":
    main()
