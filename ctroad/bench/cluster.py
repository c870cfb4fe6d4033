"""A bench grid on a Dask distributed cluster (``ctroad bench --cluster ADDRESS``).

An executor for :func:`ctroad.bench.grid.run_grid`: each run is one task of the
scheduler at ADDRESS, the same :func:`~ctroad.bench.grid.run_one` the local pool runs,
and its row comes back as it ends (the journal writes it then, whatever ran it). A
worker lost mid-run (killed, its host gone) has its runs rescheduled on the others by
the scheduler; a run whose workers die ``distributed.scheduler.allowed-failures`` times
(3) is given up and named.

Each task carries its scene as loaded here, so workers need ctroad but none of the
scene files: not the OUT/scenes a generated grid writes, nor the meshes a scene names.
Every worker's ctroad is checked when the bench connects (its version, and a digest of
its code and bundled data), and each task carries the bench's, so that a worker joining
later with another ctroad refuses the run: its row would not be this ctroad's.
"""
from __future__ import annotations

import functools
import hashlib
import sys
import uuid
from concurrent.futures import CancelledError
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import ctroad
import ctroad.scenes
from ctroad import CtroadError
from ctroad.bench.grid import Job, Runs, run_one
from ctroad.scene.model import Scene, load_scene

#: What the fingerprint reads: code and the bundled data runs read (clips, avatars, libraries).
FINGERPRINTED = (".py", ".yaml", ".bvh", ".xml", ".csv")


@dataclass(frozen=True)
class Fingerprint:
    """Which ctroad a process runs: its version and a sha256 over its files."""
    version: str
    digest: str

    def __str__(self) -> str:
        return f"ctroad {self.version} (files {self.digest[:12]})"


@functools.cache
def fingerprint() -> Fingerprint:
    """This process's ctroad (computed once: ~200 files)."""
    digest = hashlib.sha256()
    for root in (Path(ctroad.__file__).parent, Path(ctroad.scenes.__file__).parent):
        for path in sorted(root.rglob("*")):
            if path.suffix in FINGERPRINTED and "__pycache__" not in path.parts and path.is_file():
                digest.update(f"{root.name}/{path.relative_to(root).as_posix()}\n".encode())
                digest.update(path.read_bytes())
    return Fingerprint(ctroad.__version__, digest.hexdigest())


def run_on_worker(job: Job, scene: Scene, client: Fingerprint) -> dict:
    """A task of the grid: the job's row, where this worker's ctroad is the client's.

    Raises:
        CtroadError: this worker's ctroad differs from the client's.
    """
    mine = fingerprint()
    if mine != client:
        raise CtroadError(f"--cluster: the Dask worker {_distributed().get_worker().address} runs {mine}, this bench "
                          f"{client}: every worker needs the same ctroad installed")
    return run_one(job, scene)


def _worker_ctroad():
    """A function that says which ctroad its process has (a Fingerprint), or why none."""
    # Local, so that cloudpickle sends it by value: a worker without ctroad can run it.
    def which():
        try:
            from ctroad.bench.cluster import fingerprint
        except ImportError as exc:
            return f"cannot import ctroad ({exc})"
        return fingerprint()
    return which


def _distributed():
    # An optional extra, and a heavy import (tornado, the scheduler's machinery): loaded
    # only for --cluster.
    try:
        import distributed
    except ImportError:
        raise CtroadError("--cluster runs the grid on Dask distributed, which is not installed: "
                          "pip install 'ctroad[cluster]'") from None
    return distributed


class DaskCluster:
    """An executor of a grid's runs on the Dask scheduler at `address`
    (``tcp://HOST:8786``; a bare ``HOST:PORT`` is tcp): ``with DaskCluster(a) as run:
    run_grid(jobs, executor=run)``. Connecting waits up to
    ``distributed.comm.timeouts.connect`` (30 s; ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT``).
    `log`: where it says which cluster runs the grid (stderr).

    Raises (on construction):
        CtroadError: distributed is not installed.
    """

    def __init__(self, address: str, log: TextIO | None = None):
        self.address = address if "://" in address else f"tcp://{address}"
        self.log = log if log is not None else sys.stderr
        self._distributed = _distributed()   # a missing extra is said before any work
        self._client = None

    def open(self) -> "DaskCluster":
        """Connect to the scheduler and check its workers' ctroad.

        Raises:
            CtroadError: the scheduler cannot be reached, or a worker has no ctroad or
                another one.
        """
        try:
            self._client = self._distributed.Client(self.address)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CtroadError(f"--cluster: cannot reach the Dask scheduler at {self.address}: {exc}") from None
        try:
            self._check_workers()
        except BaseException:
            self.close()
            raise
        return self

    def _check_workers(self) -> None:
        # Up front, so that a grid does not start on a worker it cannot use: a task sent
        # to a worker without ctroad kills it as it unpickles. (A worker that joins later
        # is checked by each run it takes: run_on_worker.)
        mine = fingerprint()
        for worker, theirs in self._client.run(_worker_ctroad(), on_error="return").items():
            if theirs != mine:
                theirs = theirs if isinstance(theirs, str) else f"runs {theirs}"
                raise CtroadError(f"--cluster: the Dask worker {worker} {theirs}, this bench {mine}: every worker "
                                  f"needs the same ctroad installed")

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> "DaskCluster":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def __call__(self, jobs: list[Job]) -> Runs:
        """(index in jobs, row) for each run as it ends.

        Raises:
            CtroadError: not opened, the scheduler was lost, a worker has no ctroad or
                another one, or a run killed its workers.
        """
        client, distributed = self._client, self._distributed
        if client is None:
            raise CtroadError("DaskCluster was not opened.")
        self._describe(client, len(jobs))
        scenes = {name: load_scene(name) for name in dict.fromkeys(j.scene for j in jobs)}
        mark, grid = fingerprint(), uuid.uuid4().hex[:8]
        # pure=False and a key per grid: two benches on one cluster never share a run
        futures = {client.submit(run_on_worker, job, scenes[job.scene], mark, key=f"ctroad-bench-{grid}-{i}",
                                 pure=False): i for i, job in enumerate(jobs)}
        try:
            for future in distributed.as_completed(futures):
                i = futures[future]
                yield i, self._row(future, jobs[i])
                future.release()   # the scheduler forgets it
        finally:   # done, an error, or Ctrl-C: what is still queued is dropped
            client.cancel(list(futures))

    def _row(self, future, job: Job) -> dict:
        try:
            return future.result()
        except self._distributed.KilledWorker as exc:
            raise CtroadError(f"--cluster: the workers running {_name(job)} died too often (Dask's allowed-failures: "
                              f"{exc}); the run itself may kill them (its memory?); the runs done are in the "
                              f"journal") from None
        except ImportError as exc:     # e.g. a planner's optional dependency
            raise CtroadError(f"--cluster: a Dask worker cannot run {_name(job)}: {exc}: every worker needs the "
                              f"same ctroad installed, with the same extras") from None
        except CancelledError:
            raise CtroadError(f"--cluster: the Dask scheduler at {self.address} dropped run {_name(job)} "
                              f"(connection lost?); the runs done are in the journal") from None

    def _describe(self, client, runs: int) -> None:
        nthreads = client.nthreads()      # worker -> its threads
        print(f"ctroad bench: {runs} runs on the Dask cluster at {self.address}: {len(nthreads)} workers, "
              f"{sum(nthreads.values())} threads" + ("" if nthreads else " (the runs wait for workers to join)"),
              file=self.log)


def _name(job: Job) -> str:
    return f"{job.planner} {Path(job.scene).name} |Q|={job.queue_size} s{job.seed}"
