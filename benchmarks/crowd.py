"""Crowds in one process: N avatars on generated crowd scenes (``ctroad scene generate
crowd``: a plaza, a corridor or a junction by the seed), every avatar's pass test in one
world (``ctroad run``'s), and where the time goes.

Per N (over its seeds): wall time over simulated time (the run's loop), planning-call
latency (the median over avatars of each one's p50, and the worst p99), collision checks
per call, where the wall time went (global planner, local planners, the segment
protocol around them, the guard, the exchange of tracks and the meter, the rest of the
frames), frames shown in collision and in contact, standoffs, avatars straight, and the
closest two avatars came. With ``--before TREE`` (a checkout of another commit, e.g. a
``git worktree``) the same scene files run there too, N by N in turn, and its table is
printed beside this one's.

    python benchmarks/crowd.py [--avatars 1,2,4,8,16,32] [--seeds 0,1,2] [--queue-size 5] [--before TREE]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: What each run hands back (one JSON line on stdout).
_RUN = r'''
import json, sys, time
import numpy as np
from ctroad.sim.runner import run_avatars
scene, q = sys.argv[1], int(sys.argv[2])
run_avatars(scene, q, 0, max_time_s=0.5)            # the kernels load, outside the timing
c0 = time.process_time()
rec = run_avatars(scene, q, 0)
cpu = time.process_time() - c0
s = rec.summary
per = list(rec.avatars.values())
lat = [np.array(r.call_latencies_s) * 1e3 for r in per if r.call_latencies_s]
print(json.dumps({
    "n": len(per), "wall": s["wall_time_s"], "sim": s["sim_time_s"], "cpu": cpu,
    "p50": float(np.median([np.median(x) for x in lat])), "p99": float(max(np.percentile(x, 99) for x in lat)),
    "calls": sum(len(x) for x in lat), "checks": sum(sum(r.call_checks) for r in per),
    "straight": sum(a["straight"] for a in s["per_avatar"].values()),
    "passed": sum(a["passed"] for a in s["per_avatar"].values()),
    "shown": s["collisions_shown"], "contacts": s["avatar_contacts_shown"], "standoffs": s.get("standoffs"),
    "closest": s["closest_avatars_m"], "timings": getattr(rec, "timings", {}) or {},
}))
'''
PARTS = (("global_planner_s", "global"), ("local_planners_s", "local"), ("protocol_s", "protocol"),
         ("guard_s", "guard"), ("exchange_s", "exchange"), ("frames_s", "frames"))


def _shim(tree: Path, into: Path) -> Path:
    """A folder that imports ctroad from `tree` as an installed checkout would (its
    top-level folders mapped into the package, as pyproject.toml maps them)."""
    pkg = into / "ctroad"
    pkg.mkdir(parents=True)
    for entry in (tree / "ctroad").iterdir():
        (pkg / entry.name).symlink_to(entry)
    for folder, name in (("scenes", "scenes"), ("nodes", "nodes"), ("messages", "messages"),
                         ("launch", "launch_files")):
        (pkg / name).symlink_to(tree / folder)
    return into


def _run(scene: Path, q: int, path: Path | None) -> dict:
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = str(path)
    out = subprocess.run([sys.executable, "-c", _RUN, str(scene), str(q)], capture_output=True, text=True, env=env,
                         cwd=tempfile.gettempdir())
    if out.returncode:
        raise RuntimeError(f"{scene.name}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _row(n: int, runs: list[dict]) -> str:
    wall = [r["wall"] / r["sim"] for r in runs]
    cpu = [r["cpu"] / r["sim"] for r in runs]
    total = {k: sum(r["timings"].get(k, 0.0) for r in runs) for k, _ in PARTS}
    spent = sum(total.values())
    where = " ".join(f"{label} {100 * total[k] / spent:.0f}%" for k, label in PARTS) if spent else "-"
    standoffs = [r["standoffs"] for r in runs]
    return (f"| {n} | {statistics.median(wall):.3f} (max {max(wall):.3f}) | {statistics.median(cpu):.3f} "
            f"| {statistics.median(r['p50'] for r in runs):.1f} | {max(r['p99'] for r in runs):.1f} "
            f"| {sum(r['checks'] for r in runs) / max(sum(r['calls'] for r in runs), 1):.0f} | {where} "
            f"| {sum(r['shown'] for r in runs)} | {sum(r['contacts'] for r in runs)} "
            f"| {sum(standoffs) if None not in standoffs else '-'} "
            f"| {sum(r['straight'] for r in runs)}/{sum(r['n'] for r in runs)} "
            f"| {min(r['closest'] for r in runs):.3f} |")


HEAD = ("| N | wall / sim (median, max) | CPU / sim | call p50 ms (median over avatars) | call p99 ms (worst) "
        "| checks a call | where the wall time went | shown | contacts | standoffs | straight | closest m |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avatars", default="1,2,4,8,16,32")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--queue-size", type=int, default=5)
    ap.add_argument("--before", type=Path, help="a checkout of another commit to run the same scenes with")
    args = ap.parse_args()
    from ctroad.cli.scene_check import torso_passes
    from ctroad.scene.generate import generate

    counts = [int(v) for v in args.avatars.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    work = Path(tempfile.mkdtemp(prefix="ctroad-crowd-"))
    before = _shim(args.before.resolve(), work / "before") if args.before else None
    tables = {"this tree": [], **({f"before ({args.before})": []} if before else {})}
    for n in counts:
        scenes = [generate("crowd", s, work / f"crowd_{s}_n{n}.yaml", check=torso_passes, avatars=n)[0] for s in seeds]
        runs = {label: [] for label in tables}
        for scene in scenes:     # the two trees in turn, scene by scene
            runs["this tree"].append(_run(scene, args.queue_size, None))
            if before:
                runs[f"before ({args.before})"].append(_run(scene, args.queue_size, before))
        for label, rows in runs.items():
            tables[label].append(_row(n, rows))
            print(f"{label}: {tables[label][-1]}", flush=True)
    for label, rows in tables.items():
        print(f"\n{label}, |Q| {args.queue_size}, seeds {args.seeds} (plaza, corridor, junction by seed):\n{HEAD}")
        print("\n".join(rows))


if __name__ == "__main__":
    main()
