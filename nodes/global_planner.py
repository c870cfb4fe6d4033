"""global_planner: /plan/request -> /plan/root (the torso's path, timed at walking speed).

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

from ctroad.messages.avatar import PLAN_REQUEST, PLAN_ROOT, PlanRequest
from ctroad.planning.global_planner import GlobalPlanner
from ctroad.runtime.collector import collection_deferred
from ctroad.runtime.node import Node, run_node
from ctroad.runtime.parameters import Parameters
from ctroad.session import parameters as run_params
from ctroad.session.protocol import plan_root
from ctroad.session.wire import request_from_message, root_message


class GlobalPlannerNode(Node):
    PARAMETERS = Parameters(run_params.SCENE, run_params.AVATAR, run_params.PARAMS, run_params.SKELETON,
                            rules=(run_params.avatar_in_scene, run_params.skeleton_in_scene))

    def setup(self) -> None:
        self.world = run_params.node_world(self)
        self.planner = GlobalPlanner(self.world.checker, self.world.params, yields_to=self.world.yields_to)
        self.world.checker.warm_up()   # compiled kernels load now, not in the first call
        self.out = self.publisher(PLAN_ROOT)
        self.subscribe(PLAN_REQUEST, self.on_request)

    def on_request(self, msg: PlanRequest) -> None:
        with collection_deferred:   # the collector's passes after the answer is out (ctroad.runtime.collector)
            plan = plan_root(self.planner, self.world.skeleton, request_from_message(msg, self.world.skeleton))
            self.out.publish(root_message(msg, plan))


def main() -> None:
    run_node(GlobalPlannerNode, "global_planner")


if __name__ == "__main__":
    main()
