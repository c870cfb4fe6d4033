"""`ctroad bench --cluster` on a real Dask cluster: a scheduler and two workers as
processes, one of them on a second host (a network namespace), against the local pool."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from ctroad import CtroadError
from ctroad.cli import main
from tests.dask_procs import DaskProcs
from tests.netns import second_host  # noqa: F401  (the fixture)

pytest.importorskip("distributed", reason="the cluster extra is not installed (pip install -e '.[cluster]')")

GRID = ["bench", "--scenes", "A,B,C,D", "--seeds", "0,1,2", "--queues", "5", "--planners", "ctroadmap", "--no-plots"]
RUNS = 12
#: What a run measures of the host, not of the run: the rest must be equal, bit for bit.
TIMED = {"wall_time_s", "wall_per_sim", "plan_call_ms_p50", "plan_call_ms_p99", "call_ms"}
BENCH = [sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())"]


def journal(out) -> list[dict]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


def untimed(out) -> dict[tuple, dict]:
    """The grid's rows by job, without what the host's speed decides."""
    entries = journal(out)
    rows = {tuple(e["job"]): {k: v for k, v in e["row"].items() if k not in TIMED} for e in entries}
    assert len(rows) == len(entries), "a run is in the journal twice"
    return rows


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    """The same grid on the local pool of two processes."""
    out = tmp_path_factory.mktemp("local") / "b"
    assert main([*GRID, "--jobs", "2", "--out", str(out)]) == 0
    rows = untimed(out)
    assert len(rows) == RUNS and all(r["keyframes_sha256"] for r in rows.values())
    return rows


def bench(address: str, out, *more: str) -> subprocess.Popen:
    return subprocess.Popen([*BENCH, *GRID, "--cluster", address, "--out", str(out), *more],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_until(what, timeout: float = 120, why: str = "") -> None:
    deadline = time.monotonic() + timeout
    while not what():
        assert time.monotonic() < deadline, f"timed out waiting for {why}"
        time.sleep(0.05)


def test_ctrl_c_stops_a_cluster_grid_and_resume_finishes_it_equal_to_the_local_pools(tmp_path, local_rows):
    out = tmp_path / "b"
    with DaskProcs(tmp_path / "dask") as cluster:
        address = cluster.scheduler()
        cluster.worker("w1")
        cluster.worker("w2")
        cluster.wait_for(2)
        proc = bench(address, out)
        wait_until(lambda: (out / "runs.jsonl").exists() and len(journal(out)) >= 1, why="a first run")
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err[-2000:]
        assert "Traceback" not in err and "ctroad bench: stopped;" in err and "--resume" in err
        assert f"{RUNS} runs on the Dask cluster at {address}: 2 workers, 2 threads" in err
        kept = len(journal(out))
        assert 1 <= kept < RUNS
        # the scheduler forgets the stopped grid's runs (a worker drops the one in hand when done)
        wait_until(lambda: cluster.client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) == 0,
                   timeout=30, why="the scheduler to drop the stopped grid")

        proc = bench(address, out, "--resume")
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]
        assert f"{kept} of {RUNS} runs kept" in err and f"{RUNS - kept} runs on the Dask cluster" in err
    assert untimed(out) == local_rows


def test_a_worker_killed_mid_grid_on_a_second_host_has_its_runs_run_again(tmp_path, second_host, local_rows):  # noqa: F811
    out = tmp_path / "b"
    with DaskProcs(tmp_path / "dask") as cluster:
        address = cluster.scheduler(host=second_host.here)
        cluster.worker("here", host=second_host.here)
        cluster.worker("there", host=second_host.there, wrap=second_host.cmd)
        cluster.wait_for(2)
        there = cluster.addresses()["there"]
        assert there.startswith(f"tcp://{second_host.there}:")
        proc = bench(address, out)
        held: list = []

        def there_holds_runs() -> bool:
            held[:] = cluster.client.processing(workers=[there]).get(there, [])
            return bool(held) and (out / "runs.jsonl").exists() and len(journal(out)) >= 1
        wait_until(there_holds_runs, why="the second host's worker to hold runs")
        cluster.kill("there")
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]

        # each run it held: lost with it, then run again (elsewhere) to the end
        # (a lambda: the scheduler cannot import this module; the story: (key, from, to, ...))
        moves = cluster.client.run_on_scheduler(
            lambda dask_scheduler: {k: [(s[1], s[2]) for s in dask_scheduler.story(k)] for k in held})
        for key in held:
            assert ("processing", "released") in moves[key], moves[key]
            assert moves[key].index(("processing", "memory")) > moves[key].index(("processing", "released"))
    assert untimed(out) == local_rows       # every run once, each as the local pool ran it


def test_cluster_refuses_jobs_and_says_a_scheduler_is_out_of_reach_losing_nothing(tmp_path, capsys):
    import dask

    assert main([*GRID, "--cluster", "tcp://127.0.0.1:8786", "--jobs", "2", "--out", str(tmp_path / "x")]) == 2
    assert "--jobs sizes the local pool" in capsys.readouterr().err and not (tmp_path / "x").exists()
    out = tmp_path / "b"
    out.mkdir()
    (out / "runs.jsonl").write_text('{"job": ["A", 5, 0, "ctroadmap", ""], "row": {}}\n')
    with socket.socket() as s:     # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main([*GRID, "--cluster", f"127.0.0.1:{port}", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in err
    assert len(journal(out)) == 1          # the journal as it was


def test_cluster_without_distributed_names_the_extra():
    r = subprocess.run([sys.executable, "-c", "import sys; sys.modules['distributed'] = None; "
                        "from ctroad.cli import main; sys.exit(main())", *GRID, "--cluster", "tcp://127.0.0.1:1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "pip install 'ctroad[cluster]'" in r.stderr and "Traceback" not in r.stderr


def test_a_worker_without_ctroad_is_one_line_naming_what_it_needs(tmp_path):
    without = tmp_path / "without_ctroad.py"       # the worker's Python cannot import ctroad
    without.write_text("import sys\nsys.modules['ctroad'] = None\n")
    with DaskProcs(tmp_path / "dask") as cluster:
        address = cluster.scheduler()
        cluster.worker("bare", preload=str(without))
        cluster.wait_for(1)
        proc = bench(address, tmp_path / "b")
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err[-2000:]
    assert "cannot import ctroad" in err and "every worker needs the same ctroad installed" in err
    assert "Traceback" not in err and not (tmp_path / "b").exists()      # before anything ran


def test_a_worker_with_another_ctroad_refuses_the_run():
    """What a worker that joined after the check does with a run (here, in a worker of
    a cluster in this process)."""
    from distributed import Client, LocalCluster

    from ctroad.bench.cluster import Fingerprint, fingerprint, run_on_worker
    from ctroad.bench.grid import Job
    from ctroad.scene.model import load_scene

    other = Fingerprint(fingerprint().version, "0" * 64)
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster, Client(cluster) as client:
        future = client.submit(run_on_worker, Job("A", 5, 0, "canned"), load_scene("A"), other)
        with pytest.raises(CtroadError, match=r"the Dask worker .+ runs ctroad 0\.1\.0 \(files [0-9a-f]{12}\), "
                                              r"this bench ctroad 0\.1\.0 \(files 000000000000\): every worker"):
            future.result()
