"""local_planner: one body group's C-T roadmap search (or another planner, by name).

One program, one process per group. The waist plans on /plan/root; an arm waits for
the waist's answer for the same segment (the paper's decoupled order), then plans on
top of it. Answers go to /plan/<group>, success or failure, with statistics.

Parameters: scene, group (waist | hl | hr), planner (registry name, "ctroadmap"),
seed (int), params (JSON overrides, "").
"""
from __future__ import annotations

import numpy as np

from ctroad.messages.avatar import GROUP_TOPICS, PLAN_ROOT, PLAN_WAIST, GroupPlan, RootPlan
from ctroad.planning import registry
from ctroad.planning.segment import GroupPlanner
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.sim.world import World

NS = 1e9


class LocalPlannerNode(Node):
    def setup(self) -> None:
        self.group = self.param("group")
        if self.group not in GROUP_TOPICS:
            raise NodeError(f"parameter group must be one of {', '.join(GROUP_TOPICS)}, got {self.group!r}")
        world = World.build(self.param("scene"), self.param("params", ""))
        self.planner_name = self.param("planner", "ctroadmap")
        self.core = GroupPlanner(self.group, world.checker, world.params, registry.create(self.planner_name),
                                 seed=self.param("seed", 0))
        self.sk = world.skeleton
        self.out = self.publisher(GROUP_TOPICS[self.group])
        self.roots: dict[int, RootPlan] = {}
        self.waists: dict[int, GroupPlan] = {}
        self.subscribe(PLAN_ROOT, self.on_root)
        if self.group != "waist":
            self.subscribe(PLAN_WAIST, self.on_waist)

    def on_root(self, msg: RootPlan) -> None:
        if not msg.success:
            return  # the segment failed already; playback knows
        self.roots[msg.segment] = msg
        self._try(msg.segment)

    def on_waist(self, msg: GroupPlan) -> None:
        if msg.success:
            self.waists[msg.segment] = msg
            self._try(msg.segment)

    def _try(self, segment: int) -> None:
        root = self.roots.get(segment)
        waist = self.waists.get(segment)
        if root is None or (self.group != "waist" and waist is None):
            return
        for table in (self.roots, self.waists):  # this segment and older ones are done
            for s in [s for s in table if s <= segment]:
                del table[s]
        start = np.asarray(root.start, dtype=float)
        times_s = np.asarray(root.times_ns, dtype=np.int64) / NS
        parents = np.repeat(start[None, :], len(times_s), axis=0)
        parents[:, self.sk.group_slice("root")] = root.poses
        if waist is not None:
            parents[1:, self.sk.group_slice("waist")] = waist.keyframes
        result = self.core.plan(segment, parents, start[self.sk.group_slice(self.group)], times_s,
                                np.asarray(root.distances, float))
        s = result.stats
        frames = result.keyframes if result.success else np.zeros((0, len(self.sk.groups[self.group])))
        self.out.publish(GroupPlan(segment, self.group, self.planner_name, result.success, frames, s.expanded,
                                   s.checks, s.added, s.elapsed_s, s.budget_exhausted, result.reason))


def main() -> None:
    run_node(LocalPlannerNode, "local_planner")


if __name__ == "__main__":
    main()
