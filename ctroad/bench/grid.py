"""Running the grid of pass tests and aggregating it per (scene, |Q|, planner) cell.

Aggregation follows the paper's Table 1: pass and straight rates over every run;
stuck times, pass time, planner calls, their success rate and collision checks
averaged over the *passing* runs only. What the paper does not report is averaged
over every run (collisions shown: a defect wherever it happens; naturalness),
and planning latency is the p50/p99 of every call of every run of the cell.
"""
from __future__ import annotations

import multiprocessing
import signal
import statistics
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np


@dataclass(frozen=True)
class Job:
    scene: str                 # A..D or a scene file
    queue_size: int
    seed: int
    planner: str
    label: str = ""            # the row's cell key: the scene (A..D) or a generated scene's family
    params: str = ""           # parameter overrides (NAME=VALUE items), as `ctroad run --param` takes them


def jobs_for(scenes: Iterable[str], queues: Iterable[int], seeds: Iterable[int],
             planners: Iterable[str], labels: dict[str, str] | None = None, params: str = "") -> list[Job]:
    """Every scene x |Q| x seed x planner, the planners of one run side by side (a spell
    of a shared host then slows them alike, not one planner's whole grid); `labels` names
    the cell a scene's rows go to (a family for generated scenes; the scene itself
    otherwise); `params`: overrides for every run."""
    labels = labels or {}
    planners = list(planners)
    return [Job(sc, q, s, p, labels.get(sc, sc), params)
            for sc in scenes for q in queues for s in seeds for p in planners]


def run_one(job: Job) -> dict:
    """One pass test (every avatar's in one world, for a scene with several) -> its
    row (:mod:`ctroad.bench.rows`), with the latency (ms) of each planning call."""
    from ctroad.bench.rows import pass_test_row, world_row
    from ctroad.params import Params
    from ctroad.scene.model import load_scene
    from ctroad.sim.runner import run_avatars, run_pass_test

    params = Params().with_overrides(job.params)
    if load_scene(job.scene).avatars:
        row = world_row(run_avatars(job.scene, job.queue_size, job.seed, job.planner, params=params))
    else:
        row = pass_test_row(run_pass_test(job.scene, job.queue_size, job.seed, job.planner, params=params))
    # the paper's rows are keyed by A..D; a generated scene's by its family
    row["scene_name"], row["scene"] = row["scene"], job.label or job.scene
    return row


def _worker_ignores_ctrl_c() -> None:
    # Ctrl-C reaches the whole process group: only the parent acts on it (it stops the
    # workers), so a stopped grid prints one line, not a traceback per worker.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_indexed(item: tuple[int, Job]) -> tuple[int, dict]:
    return item[0], run_one(item[1])


def run_grid(jobs: list[Job], workers: int = 2, on_done: Callable[[Job, dict], None] | None = None) -> list[dict]:
    """Every job's row, in the order of `jobs`; `on_done(job, row)` as each one ends
    (in the order they end). workers <= 1 runs in this process. Ctrl-C
    (KeyboardInterrupt) stops the workers at once and propagates: what `on_done` has
    seen is all that ran."""
    rows: list[dict | None] = [None] * len(jobs)
    if workers <= 1:
        for i, job in enumerate(jobs):
            rows[i] = run_one(job)
            if on_done:
                on_done(job, rows[i])
        return rows  # type: ignore[return-value]
    # fork: the workers start from this process's imports (the kernels' cache is warm)
    with multiprocessing.get_context("fork").Pool(workers, initializer=_worker_ignores_ctrl_c) as pool:
        for i, row in pool.imap_unordered(_run_indexed, list(enumerate(jobs))):   # leaving: terminate()
            rows[i] = row
            if on_done:
                on_done(jobs[i], row)
    return rows  # type: ignore[return-value]


def _mean(values) -> float | None:
    values = [float(v) for v in values if v is not None]
    return statistics.fmean(values) if values else None


# cell column -> (summary key, over passing runs only?)
AVERAGED = {
    "stuck_times": ("stuck_times", True),
    "passed_time_s": ("passed_time_s", True),
    "planner_calls_total": ("planner_calls_total", True),
    "planner_success_rate": ("planner_success_rate", True),
    "collision_checks_total": ("collision_checks_total", True),
    "collisions_shown": ("collisions_shown", False),
    "self_collisions_shown": ("self_collisions_shown", False),
    "naturalness_rad": ("naturalness_rad", False),
    "upper_jerk_mean_rad_s3": ("upper_jerk_mean_rad_s3", False),
    "upper_jerk_p98_rad_s3": ("upper_jerk_p98_rad_s3", False),
    "rms_from_reference_waist_rad": ("rms_from_reference_waist_rad", False),
    "rms_from_reference_hl_rad": ("rms_from_reference_hl_rad", False),
    "rms_from_reference_hr_rad": ("rms_from_reference_hr_rad", False),
    "foot_skating_ratio": ("foot_skating_ratio", False),
    "avatar_contacts_shown": ("avatar_contacts_shown", False),
    "wall_per_sim": ("wall_per_sim", False),
}


def aggregate(rows: list[dict]) -> list[dict]:
    """One dict per (scene, avatars, queue_size, planner), in first-seen order. A
    crowd's cell also has the share of its avatars that passed and went straight
    and the closest two came in any run."""
    cells: dict[tuple, list[dict]] = {}
    for r in rows:
        cells.setdefault((r["scene"], r.get("avatars", 1), r["queue_size"], r["planner"]), []).append(r)
    out = []
    for (scene, avatars, q, planner), runs in cells.items():
        passing = [r for r in runs if r["passed"]]
        cell = {"scene": scene, "avatars": avatars, "queue_size": q, "planner": planner, "runs": len(runs),
                "pass_rate": _mean(r["passed"] for r in runs),
                "straight_rate": _mean(r["straight"] for r in runs)}
        for col, (key, only_passing) in AVERAGED.items():
            # .get: a journal written before a column was added lacks it
            cell[col] = _mean(r.get(key) for r in (passing if only_passing else runs))
        for col, key, alone in (("avatars_passed_rate", "avatars_passed", "passed"),
                                ("avatars_straight_rate", "avatars_straight", "straight")):
            cell[col] = sum(int(r.get(key, r[alone])) for r in runs) / (avatars * len(runs))
        closest = [r["closest_avatars_m"] for r in runs if r.get("closest_avatars_m") is not None]
        cell["closest_avatars_m"] = min(closest) if closest else None
        lat = np.concatenate([np.asarray(r["call_ms"], float) for r in runs]) if runs else np.zeros(0)
        cell["plan_call_ms_p50"] = float(np.percentile(lat, 50)) if lat.size else None
        cell["plan_call_ms_p99"] = float(np.percentile(lat, 99)) if lat.size else None
        out.append(cell)
    return out
