"""`ctroad bench` on the local pool vs a Dask cluster, side by side, over generated scenes.

The same command each time (100 generated scenes by default, one |Q|, one seed, one
planner), run as a user runs it, on the local pool (``--jobs 2``) and, alternated with
it, on a Dask cluster (``--cluster``) of:

- 2 workers on this machine (one thread each),
- those and 2 more in a second network namespace (a second host as the tests stand it
  up: a veth pair), which share this machine's cores,
- 1 worker of 2 threads (``dask worker --nthreads 2``), to show what threads give.

A shape's new workers are warmed with a small grid first (a long-lived cluster's
workers have their compiled kernels loaded; the local pool forks from a warm parent).
Per shape: runs per minute (from the journal's first line to its last, as each lands)
and the command's wall time, medians over ``--repeat`` runs, the cluster's beside the
local pool's measured between them; and whether every run's ``keyframes_sha256``
equals the local pool's.

    python benchmarks/bench_cluster.py [--families hall:25,room:25,doorways:25,corridor:25]
        [--queues 5] [--seeds 0] [--planners ctroadmap] [--repeat 1] [--out bench_out/cluster]
"""
from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.dask_procs import DaskProcs  # noqa: E402  (after the checkout is on the path)
from tests.netns import SecondHost, unavailable  # noqa: E402

BENCH = [sys.executable, "-m", "ctroad", "bench", "--scenes", "", "--no-plots"]


def timed(argv: list[str], out: Path) -> dict:
    """Run one `ctroad bench` to `out`: its wall time and when each journal line landed."""
    shutil.rmtree(out, ignore_errors=True)
    journal, stamps, done = out / "runs.jsonl", [], threading.Event()

    def watch() -> None:
        seen, last = 0, False
        while not last:
            last = done.is_set()       # one more look after the command ends
            n = journal.read_bytes().count(b"\n") if journal.exists() else 0
            stamps.extend([time.perf_counter()] * (n - seen))
            seen = n
            time.sleep(0.02)

    watcher = threading.Thread(target=watch, daemon=True)
    t0 = time.perf_counter()
    watcher.start()
    proc = subprocess.run([*argv, "--out", str(out)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    done.set()
    watcher.join()
    if proc.returncode:
        raise RuntimeError(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    # by the scene file's name: each command writes its generated scenes to its own folder
    rows = {(Path(e["job"][0]).name, *e["job"][1:]): e["row"]["keyframes_sha256"]
            for e in map(json.loads, journal.read_text().splitlines())}
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0]) * 60 if len(stamps) > 1 else float("nan")
    return {"wall_s": wall, "runs_per_min": rate, "rows": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="hall:25,room:25,doorways:25,corridor:25")
    ap.add_argument("--queues", default="5")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--planners", default="ctroadmap")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration (local and cluster alternated)")
    ap.add_argument("--out", default="bench_out/cluster")
    args = ap.parse_args()
    out = Path(args.out).resolve()
    grid = [*BENCH, "--families", args.families, "--queues", args.queues, "--seeds", args.seeds,
            "--planners", args.planners]
    warm = [*BENCH, "--families", "hall:4", "--queues", args.queues, "--seeds", args.seeds,
            "--planners", args.planners]
    reason = unavailable()
    if reason:
        print(f"bench_cluster: no second namespace ({reason}): 2 + 2 skipped", file=sys.stderr)
    table = []
    with SecondHost() if reason is None else contextlib.nullcontext() as host, DaskProcs(out / "dask") as cluster:
        here = host.here if host else "127.0.0.1"
        address = cluster.scheduler(host=here)

        def start(names: list[str], nthreads: int = 1, there: bool = False) -> None:
            joined = len(cluster.addresses())
            for name in names:
                cluster.worker(name, host=host.there if there else here, nthreads=nthreads,
                               wrap=host.cmd if there else list)
            cluster.wait_for(joined + len(names))
            timed([*warm, "--cluster", address], out / "warm")    # every worker's kernels loaded

        def stop(names: list[str]) -> None:
            for name in names:
                cluster.procs[name].terminate()
                cluster.procs[name].wait(timeout=30)
            deadline = time.monotonic() + 30
            while set(cluster.addresses()) & set(names) and time.monotonic() < deadline:
                time.sleep(0.1)

        # The cluster's shapes one after another, each measured beside the local pool.
        shapes = [("2 workers here", lambda: start(["w1", "w2"]))]
        if host:
            shapes.append(("2 here + 2 in a second namespace", lambda: start(["n1", "n2"], there=True)))
        shapes.append(("1 worker of 2 threads",
                       lambda: (stop([n for n in ("w1", "w2", "n1", "n2") if n in cluster.procs]),
                                start(["t1"], nthreads=2))))
        for name, setup in shapes:
            setup()
            local, dask = [], []
            for rep in range(args.repeat):
                local.append(timed([*grid, "--jobs", "2"], out / "local"))
                dask.append(timed([*grid, "--cluster", address], out / "dask_run"))
                print(f"bench_cluster: {name}: local {local[-1]['wall_s']:.1f} s, cluster {dask[-1]['wall_s']:.1f} s",
                      file=sys.stderr)
            table.append((name, local, dask))

    base = table[0][1][0]["rows"]
    print(f"\n{len(base)} runs ({args.families}, |Q| {args.queues}, seed {args.seeds}, {args.planners}); "
          f"medians of {args.repeat}; this 2-core machine, shared\n")
    print("| Dask cluster | local pool (2 jobs) runs/min | cluster runs/min | cluster / local "
          "| wall s local / cluster | fingerprints equal to local |")
    print("|---|---|---|---|---|---|")
    for name, local, dask in table:
        lr, dr = (statistics.median(r["runs_per_min"] for r in x) for x in (local, dask))
        lw, dw = (statistics.median(r["wall_s"] for r in x) for x in (local, dask))
        same = all(r["rows"] == base for r in local + dask)
        print(f"| {name} | {lr:.1f} | {dr:.1f} | {dr / lr:.2f}x | {lw:.1f} / {dw:.1f} | "
              f"{'yes' if same else 'NO'}, {len(base)} runs |")


if __name__ == "__main__":
    main()
