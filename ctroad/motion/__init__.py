"""Animation clips, activity graphs built from them, and goal functions."""
from ctroad.motion.clips import Clip, load_clip, load_clips, clips_dir
from ctroad.motion.activity_graph import ActivityGraph
from ctroad.motion.goal import FixedGoal, GoalFunction, PeriodicGoal

__all__ = ["Clip", "load_clip", "load_clips", "clips_dir", "ActivityGraph", "FixedGoal", "GoalFunction", "PeriodicGoal"]
