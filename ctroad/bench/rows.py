"""One bench row per run: its summary flattened to the columns the grid aggregates.

A run of one avatar gives its own summary's columns. A run of several (a crowd scene,
:func:`ctroad.sim.runner.run_avatars`) gives its world's: passed and straight when
every avatar was, how many avatars passed and went straight, the frames where avatars
touched and the closest they came; counts summed over the avatars (stuck times,
planning calls, collision checks, collisions shown, ...), success rates over all
their calls, naturalness the mean of theirs, the time to pass the last avatar's (once
all have passed), latencies the p50 / p99 of every call of every avatar, and the
committed key frames' fingerprint one digest of theirs in the scene's order.
Both carry ``avatars`` (1 for one) and ``wall_per_sim``, the wall time the run took
per second of simulated time.
"""
from __future__ import annotations

import hashlib
import math
import statistics

import numpy as np

from ctroad.bench.report import NATURALNESS

#: Per-avatar counts a world's row sums.
SUMMED = ("stuck_times", "planner_calls_total", "collision_checks_total", "self_collisions_shown",
          "avatar_collisions_shown", "keyframes_committed", "root_checks_total", "guard_checks", "starvations",
          "latency_starvations", "resets", "prefix_answers", "waits", "detours", "right_of_way_yields")
#: Per-avatar rates of their planning calls: a world's is over all its avatars' calls.
PER_CALL = ("planner_success_rate", "planner_failed_rate")
#: Per-avatar figures a world's row averages.
MEANS = ("naturalness_rad", *NATURALNESS)


def _flat(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if not isinstance(v, (dict, list))}


def _ratio(wall_s: float, sim_s: float) -> float | None:
    return round(wall_s / sim_s, 4) if sim_s > 0 else None


def pass_test_row(record) -> dict:
    """The row of one avatar's run (a :class:`ctroad.sim.runner.RunRecord`)."""
    row = _flat(record.summary)
    row["call_ms"] = [x * 1e3 for x in record.call_latencies_s]
    row.update(avatars=1, avatars_passed=int(row["passed"]), avatars_straight=int(row["straight"]),
               avatar_contacts_shown=None, closest_avatars_m=None,
               wall_per_sim=_ratio(row["wall_time_s"], row["sim_time_s"]))
    return row


def world_row(record) -> dict:
    """The row of a run of several avatars (a :class:`ctroad.sim.runner.WorldRecord`)."""
    summary = record.summary
    row = _flat(summary)
    per = list(summary["per_avatar"].values())
    for key in SUMMED:
        row[key] = sum(a[key] for a in per if a.get(key) is not None)
    calls = sum(a["planner_calls_total"] for a in per)
    for key in PER_CALL:
        row[key] = round(sum(a[key] * a["planner_calls_total"] for a in per if a[key] is not None) / calls, 4) \
            if calls else None
    for key in MEANS:
        values = [a[key] for a in per if a.get(key) is not None]
        row[key] = round(statistics.fmean(values), 5) if values else None
    times = [a["passed_time_s"] for a in per]
    row["passed_time_s"] = max(times) if None not in times else None
    row["real_time"] = all(a["real_time"] for a in per)
    digest = hashlib.sha256()
    for name, a in summary["per_avatar"].items():
        digest.update(f"{name}:{a['keyframes_sha256']}\n".encode())
    row["keyframes_sha256"] = digest.hexdigest()
    row["call_ms"] = [x * 1e3 for one in record.avatars.values() for x in one.call_latencies_s]
    lat = np.asarray(row["call_ms"], float)
    row["plan_call_ms_p50"] = round(float(np.percentile(lat, 50)), 3) if lat.size else None
    row["plan_call_ms_p99"] = round(float(np.percentile(lat, 99)), 3) if lat.size else None
    if not math.isfinite(row["closest_avatars_m"]):
        row["closest_avatars_m"] = None      # a world of one avatar: no two came near
    row.update(avatars=len(per), avatars_passed=sum(a["passed"] for a in per),
               avatars_straight=sum(a["straight"] for a in per),
               wall_per_sim=_ratio(row["wall_time_s"], row["sim_time_s"]))
    return row
