"""The paper's experiment, side by side: scenes A-D x |Q| 3..7 x 3 seeds, in process.

For the paper-faithful search (``ctroadmap-paper``) and the improved one
(``ctroadmap``), every cell's averages (over passing runs, as the paper's Table 1)
are printed beside the paper's own figures (``ctroad/data/paper_table1.csv``,
from the paper's Table 1). Also: collision checks per planning call over the
lower bound (n per local group per call), the improved/faithful ratio of checks
per call measured in the same run, and planning-call latency.

The improved search's runs, whose planning-call latency is the figure held against
the real-time aims, run one at a time (``--timed-jobs``) after the paper-faithful
ones (``--jobs`` at a time; no aim is held against their latency): beside another run, a
timed call shared the two cores' cache and memory with a search it had nothing to do
with, and whichever run the pool put beside it moved its tail. After each timed call
(outside its latency) a fixed workload is timed (:mod:`ctroad.bench.host_speed`): the
last column is how much slower than its fastest the host ran just after each cell's
slowest call, so a slow spell of the machine (the same work taking up to twice as long
for seconds at a time) reads apart from a slow call.

    python benchmarks/paper_grid.py [--jobs 2] [--timed-jobs 1] [--seeds 0,1,2] [--out bench_out]
                                    [--param clip_library=deepmimic]
"""
from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import ctroad
from ctroad.bench.host_speed import reference_s, slowness
from ctroad.params import Params
from ctroad.sim.runner import run_pass_test

PLANNERS = ("ctroadmap-paper", "ctroadmap")
TIMED = "ctroadmap"   # the improved search: its call latency is held against the aims
CALL_P99_AIM_MS = 20.0
SCENES = ("A", "B", "C", "D")
QUEUES = (3, 4, 5, 6, 7)


def one(job):
    scene, q, seed, planner, overrides = job
    host: list[float] = []
    # after each timed call (outside its latency), how fast the host runs a fixed workload
    on_call = (lambda t_s, plan, latency_s: host.append(reference_s())) if planner == TIMED else None
    rec = run_pass_test(scene, q, seed, planner, params=Params().with_overrides(overrides), on_call=on_call)
    s = rec.summary
    s["call_ms"] = [x * 1e3 for x in rec.call_latencies_s]
    s["call_checks"] = rec.call_checks
    s["host_ref_s"] = host
    return s


def paper_rows() -> dict:
    path = Path(ctroad.__file__).parent / "data" / "paper_table1.csv"
    with open(path) as fh:
        return {(r["scene"], int(r["queue_size"])): r for r in csv.DictReader(fh)}


def runs_of(results, planner, scene, q):
    return [r for r in results if r["planner"] == planner and r["scene"] == scene and r["queue_size"] == q]


def mean(values):
    values = [v for v in values if v is not None]
    return statistics.fmean(values) if values else None


def fmt(v, digits=2):
    if v is None or v == "":
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="paper-faithful runs at a time")
    ap.add_argument("--timed-jobs", type=int, default=1,
                    help="improved runs at a time (their call latency is the reported figure)")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--queues", default="3,4,5,6,7")
    ap.add_argument("--out", default="bench_out")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter override for every run, e.g. clip_library=deepmimic (repeatable)")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    queues = [int(q) for q in args.queues.split(",")]
    overrides = " ".join(args.param)
    jobs = [(sc, q, seed, pl, overrides) for pl in PLANNERS for sc in args.scenes for q in queues for seed in seeds]
    results = run_jobs(jobs, args.jobs, args.timed_jobs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    refs = [x for r in results for x in r["host_ref_s"]]
    fastest = min(refs) if refs else None
    table1 = paper_rows()
    rows = [cell_row(results, table1, sc, q, fastest) for sc in args.scenes for q in queues]
    with open(out / "paper_grid.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    table = markdown(rows)
    (out / "paper_grid.md").write_text(table + "\n")
    print(table)
    print_latency(results, refs, fastest)
    print(f"\nwrote {out / 'paper_grid.md'} and {out / 'paper_grid.csv'}")
    return 0


def run_jobs(jobs: list, workers: int, timed_workers: int) -> list[dict]:
    """Every run's summary: the untimed ones `workers` at a time, then the timed ones
    `timed_workers` at a time."""
    t0 = time.perf_counter()
    results = []
    untimed = [j for j in jobs if j[3] != TIMED]
    timed = [j for j in jobs if j[3] == TIMED]
    for batch, n in ((untimed, workers), (timed, timed_workers)):
        with ProcessPoolExecutor(max_workers=n) as pool:
            for s in pool.map(one, batch):
                results.append(s)
                print(f"\r[{len(results)}/{len(jobs)}] {s['planner']} {s['scene']} |Q|={s['queue_size']} "
                      f"seed={s['seed']}", end="", file=sys.stderr, flush=True)
    print(f"\n{len(jobs)} runs in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return results


def cell_row(results: list[dict], table1: dict, sc: str, q: int, fastest: float | None) -> dict:
    """One cell's row: the paper's figures, each variant's averages, their ratio."""
    row = {"scene": sc, "queue_size": q}
    t = table1.get((sc, q), {})
    for key in ("pass_within_30s_rate", "straight_rate", "stuck_times", "passed_time_s",
                "planner_calls_total", "planner_success_rate", "collision_checks_total", "real_time"):
        row[f"table1_{key}"] = t.get(key, "")
    per_call = {}
    for pl in PLANNERS:
        tag = "faithful" if pl == "ctroadmap-paper" else "improved"
        runs = runs_of(results, pl, sc, q)
        ok = [r for r in runs if r["passed"]]
        row[f"{tag}_pass"] = len(ok) / len(runs)
        row[f"{tag}_straight"] = sum(r["straight"] for r in runs) / len(runs)
        row[f"{tag}_stuck"] = mean([r["stuck_times"] for r in ok])
        row[f"{tag}_time_s"] = mean([r["passed_time_s"] for r in ok])
        row[f"{tag}_calls"] = mean([r["planner_calls_total"] for r in ok])
        row[f"{tag}_success"] = mean([r["planner_success_rate"] for r in ok])
        row[f"{tag}_checks"] = mean([r["collision_checks_total"] for r in runs])
        row[f"{tag}_collisions_shown"] = sum(r["collisions_shown"] for r in runs)
        calls = [c for r in runs for c in r["call_checks"]]
        per_call[tag] = statistics.median(calls) if calls else None
        row[f"{tag}_checks_per_call_over_lb"] = per_call[tag] / (3 * q) if calls else None
        ms = [m for r in runs for m in r["call_ms"]]
        row[f"{tag}_call_ms_p50"] = float(np.percentile(ms, 50)) if ms else None
        row[f"{tag}_call_ms_p99"] = float(np.percentile(ms, 99)) if ms else None
    timed = [(m, h) for r in runs_of(results, TIMED, sc, q) for m, h in zip(r["call_ms"], r["host_ref_s"])]
    # how slow the host ran just after the cell's slowest call: a slow spell or the call
    row["improved_host_slowness_at_max"] = max(timed)[1] / fastest if timed else None
    row["improved_over_faithful_checks_per_call"] = (
        per_call["improved"] / per_call["faithful"] if per_call.get("faithful") else None)
    return row


def markdown(rows: list[dict]) -> str:
    lines = [
        "| cell | Table 1 (paper): pass / straight / stuck / checks / real time "
        "| faithful: pass / straight / stuck / checks / shown "
        "| improved: pass / straight / stuck / time s / calls / success / checks / shown "
        "| checks per call over lower bound: faithful / improved | improved/faithful | improved call ms p50 / p99 "
        "| host slowness at the slowest call |",
        "|" + "---|" * 7,
    ]
    for r in rows:
        lines.append(
            f"| {r['scene']},{r['queue_size']} "
            f"| {fmt(r['table1_pass_within_30s_rate'])} / {fmt(r['table1_straight_rate'])} / "
            f"{fmt(r['table1_stuck_times'])} / {fmt(r['table1_collision_checks_total'])} / {fmt(r['table1_real_time'])} "
            f"| {fmt(r['faithful_pass'])} / {fmt(r['faithful_straight'])} / {fmt(r['faithful_stuck'], 1)} / "
            f"{fmt(r['faithful_checks'], 0)} / {r['faithful_collisions_shown']} "
            f"| {fmt(r['improved_pass'])} / {fmt(r['improved_straight'])} / {fmt(r['improved_stuck'], 1)} / "
            f"{fmt(r['improved_time_s'], 1)} / {fmt(r['improved_calls'], 1)} / {fmt(r['improved_success'])} / "
            f"{fmt(r['improved_checks'], 0)} / {r['improved_collisions_shown']} "
            f"| {fmt(r['faithful_checks_per_call_over_lb'], 1)} / {fmt(r['improved_checks_per_call_over_lb'], 1)} "
            f"| {fmt(r['improved_over_faithful_checks_per_call'])} "
            f"| {fmt(r['improved_call_ms_p50'], 1)} / {fmt(r['improved_call_ms_p99'], 1)} "
            f"| {fmt(r['improved_host_slowness_at_max'])} |"
        )
    return "\n".join(lines)


def print_latency(results: list[dict], refs: list[float], fastest: float | None) -> None:
    """The timed calls of scene D |Q|=7, the host's slowness after every timed call, and
    the calls over the aim."""
    d7 = [m for r in results if r["planner"] == TIMED and r["scene"] == "D" and r["queue_size"] == 7
          for m in r["call_ms"]]
    if d7:
        print(f"\nplanning call (all groups), improved, scene D |Q|=7: p50 {np.percentile(d7, 50):.1f} ms, "
              f"p99 {np.percentile(d7, 99):.1f} ms, beside T_interval = {Params().t_interval_s * 1e3:.0f} ms")
    if refs:
        slow = np.array(slowness(refs))
        print(f"\nhost slowness after each timed call (a fixed {fastest * 1e3:.2f} ms workload over its fastest): "
              f"p50 {np.percentile(slow, 50):.2f}, p90 {np.percentile(slow, 90):.2f}, p99 {np.percentile(slow, 99):.2f}, "
              f"max {slow.max():.2f}")
        over = sorted(((m, h / fastest, r["scene"], r["queue_size"]) for r in results if r["planner"] == TIMED
                       for m, h in zip(r["call_ms"], r["host_ref_s"]) if m > CALL_P99_AIM_MS), reverse=True)
        print(f"timed calls over {CALL_P99_AIM_MS:.0f} ms: {len(over)}"
              + "".join(f"; {sc},{q} {m:.1f} ms (host {h:.2f})" for m, h, sc, q in over[:10]))


if __name__ == "__main__":
    sys.exit(main())
