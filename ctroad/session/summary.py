"""A run's summary: the paper's Table 1 columns plus ctroad's own, built one way (by
the session) for the in-process runner and the playback node, so both report the
same keys; and its text form for a terminal."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ctroad.params import Params
from ctroad.playback.loop import Playback

SUMMARY_ROWS = (
    ("passed", "passed within the time limit"),
    ("straight", "passed in one go (never stuck)"),
    ("stuck_times", "times stuck"),
    ("passed_time_s", "time to the finish line (s)"),
    ("planner_calls_total", "planning calls"),
    ("planner_success_rate", "planning success rate"),
    ("collision_checks_total", "collision checks (local planners)"),
    ("collisions_shown", "frames that collided"),
    ("self_collisions_shown", "  of which with its own body"),
    ("waits", "segments slowed or stood for something moving"),
    ("detours", "segments off the lane around an obstacle"),
    ("plan_call_ms_p50", "planning call p50 (ms)"),
    ("plan_call_ms_p99", "planning call p99 (ms)"),
    ("keyframes_sha256", "committed key frames (sha256)"),
)


@dataclass
class RunTally:
    """What a run accumulates besides the playback's own counters."""

    call_latencies_s: list[float] = field(default_factory=list)
    call_checks: list[int] = field(default_factory=list)      # local planners' checks per call
    root_checks: int = 0
    slack_s: list[float] = field(default_factory=list)        # per call: time the queue had left
    latency_starvations: int = 0                              # ran dry while a plan was outstanding


def summarize(*, scene: str, queue_size: int, seed: int, planner: str, guard: bool, params: Params,
              pb: Playback, tally: RunTally, passed_at: float | None, stuck_times: int, sim_time_s: float,
              wall_time_s: float, departure: float | None = None, extra: dict | None = None) -> dict:
    """`departure`: the shown frames' mean departure from the goal functions (rad)."""
    stats = pb.stats
    calls = stats.answers
    lat = np.array(tally.call_latencies_s) * 1e3 if tally.call_latencies_s else np.zeros(1)
    per_call = np.array(tally.call_checks) / (3 * queue_size) if tally.call_checks else np.zeros(1)
    slack = np.array(tally.slack_s) * 1e3 if tally.slack_s else np.zeros(1)
    out = {
        "scene": scene,
        "queue_size": queue_size,
        "seed": seed,
        "planner": planner,
        "guard": guard,
        "passed": passed_at is not None,
        "straight": passed_at is not None and stuck_times == 0,
        "stuck_times": stuck_times,
        "passed_time_s": round(passed_at, 4) if passed_at is not None else None,
        "planner_calls_total": calls,
        "planner_success_rate": round(stats.successes / calls, 4) if calls else None,
        "planner_failed_rate": round(stats.failures / calls, 4) if calls else None,
        "collision_checks_total": int(sum(tally.call_checks)),
        "collisions_shown": stats.collisions_shown,
        "self_collisions_shown": stats.self_collisions_shown,
        "avatar_collisions_shown": stats.avatar_collisions_shown,
        "naturalness_rad": round(departure, 5) if departure is not None else None,
        "keyframes_sha256": pb.queue.fingerprint(),
        "keyframes_committed": stats.keyframes_committed,
        "root_checks_total": tally.root_checks,
        "guard_checks": stats.guard_checks,
        "starvations": stats.starvations,
        "latency_starvations": tally.latency_starvations,
        "real_time": tally.latency_starvations == 0,
        "resets": stats.resets,
        "prefix_answers": stats.prefixes,
        "waits": stats.waits,
        "detours": stats.detours,
        "right_of_way_yields": stats.yields,
        "sim_time_s": round(sim_time_s, 4),
        "checks_per_call_over_lower_bound_median": round(float(np.median(per_call)), 3),
        "plan_call_ms_p50": round(float(np.percentile(lat, 50)), 3),
        "plan_call_ms_p99": round(float(np.percentile(lat, 99)), 3),
        "plan_slack_ms_p50": round(float(np.percentile(slack, 50)), 3),
        "plan_slack_ms_min": round(float(slack.min()), 3),
        "wall_time_s": round(wall_time_s, 3),
        "first_contacts": [f"{c.shape}~{c.other}" for c in stats.contacts[:5]],
    }
    out.update(extra or {})
    out["params"] = params.to_dict()
    return out


def format_summary(summary: dict) -> str:
    """The summary's main rows as aligned text, under a header naming the run."""
    head = f"scene {summary['scene']}  |Q|={summary['queue_size']}  seed={summary['seed']}  planner={summary['planner']}"
    width = max(len(label) for _, label in SUMMARY_ROWS)
    lines = [head, "-" * len(head)]
    for key, label in SUMMARY_ROWS:
        lines.append(f"{label:<{width}}  {summary.get(key)}")
    return "\n".join(lines)
