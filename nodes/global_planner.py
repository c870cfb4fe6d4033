"""global_planner: /plan/request -> /plan/root (the torso's path, timed at walking speed).

A request is costed before any of it is planned (``PlanRequest.cost``): key frames
beyond the planner's horizon in seconds, or other avatars' tracks that would cost more
than one request may, are refused (counted and logged once per kind) and answered
with a failed root, so playback asks again and a lockstep run goes on.

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

from ctroad.collision.swept import sweeper
from ctroad.messages.avatar import PLAN_REQUEST, PLAN_ROOT, PlanRequest, planning_horizon_s
from ctroad.planning.global_planner import GlobalPlanner
from ctroad.runtime.collector import collection_deferred
from ctroad.runtime.node import Node, run_node
from ctroad.runtime.parameters import Parameters
from ctroad.session import parameters as run_params
from ctroad.session.protocol import plan_root
from ctroad.session.wire import refused_root, request_from_message, root_message


class GlobalPlannerNode(Node):
    PARAMETERS = Parameters(run_params.SCENE, run_params.AVATAR, run_params.PARAMS, run_params.SKELETON,
                            rules=(run_params.avatar_in_scene, run_params.skeleton_in_scene))

    def setup(self) -> None:
        self.world = run_params.node_world(self)
        self.planner = GlobalPlanner(self.world.checker, self.world.params, yields_to=self.world.yields_to)
        self.world.checker.warm_up()   # compiled kernels load now, not in the first call
        self.horizon_s = planning_horizon_s(self.world.params.t_interval_s)
        self.parts = len(sweeper(self.world.skeleton).parts)   # another avatar's moving bodies
        self.out = self.publisher(PLAN_ROOT)
        self.subscribe(PLAN_REQUEST, self.on_request)

    def on_request(self, msg: PlanRequest) -> None:
        refused = msg.cost().refusal(self.horizon_s, self.parts)
        if refused is not None:
            kind, detail = refused
            self.refusals.add(self.wire_name(PLAN_REQUEST), kind, detail)
            self.out.publish(refused_root(msg, f"refused: {kind}"))
            return
        with collection_deferred:   # the collector's passes after the answer is out (ctroad.runtime.collector)
            plan = plan_root(self.planner, self.world.skeleton, request_from_message(msg, self.world.skeleton))
            self.out.publish(root_message(msg, plan))


def main() -> None:
    run_node(GlobalPlannerNode, "global_planner")


if __name__ == "__main__":
    main()
