"""A Dask cluster as real processes (`dask scheduler`, `dask worker`), for the tests
and benchmarks of ``ctroad bench --cluster``.

    with DaskProcs(tmp_path) as cluster:
        address = cluster.scheduler(host="127.0.0.1")
        cluster.worker("w1"); cluster.worker("w2", wrap=second_host.cmd, host=second_host.there)
        cluster.wait_for(2)

Each process is this interpreter's (`python -m dask ...`), so a worker imports the
ctroad of this checkout; workers run one thread, without a nanny (a killed worker is
gone, not restarted). Leaving kills every process it started and waits for them.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable


class DaskProcs:
    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.address = ""
        self.procs: dict[str, subprocess.Popen] = {}
        self._client = None

    def _start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "w")
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()
        self.procs[name] = proc
        return proc

    def scheduler(self, host: str = "127.0.0.1", timeout: float = 60) -> str:
        """Start the scheduler on `host` (a free port) -> its address, once it listens."""
        self.folder.mkdir(parents=True, exist_ok=True)
        file = self.folder / "scheduler.json"
        proc = self._start("scheduler", [sys.executable, "-m", "dask", "scheduler", "--host", host, "--port", "0",
                                         "--dashboard-address", f"{host}:0", "--scheduler-file", str(file)])
        deadline = time.monotonic() + timeout
        while not file.exists() or not file.read_text().strip().endswith("}"):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the Dask scheduler did not start:\n{self.log('scheduler')}")
            time.sleep(0.05)
        self.address = json.loads(file.read_text())["address"]
        return self.address

    def worker(self, name: str, host: str = "127.0.0.1", wrap: Callable[[list[str]], list[str]] = list,
               nthreads: int = 1, preload: str = "") -> subprocess.Popen:
        """Start a worker of the scheduler, listening on `host`; `wrap`: how to run the
        command elsewhere (e.g. :meth:`tests.netns.SecondHost.cmd`); `preload`: a script
        the worker runs first (``dask worker --preload``)."""
        argv = [sys.executable, "-m", "dask", "worker", self.address, "--name", name, "--host", host,
                "--nthreads", str(nthreads), "--no-nanny", "--dashboard-address", f"{host}:0",
                "--local-directory", str(self.folder / name), *(["--preload", preload] if preload else [])]
        return self._start(name, wrap(argv))

    @property
    def client(self):
        """A client of the scheduler, to watch it (opened on first use)."""
        if self._client is None:
            from distributed import Client
            self._client = Client(self.address, timeout=30)
        return self._client

    def wait_for(self, n: int, timeout: float = 120) -> None:
        try:
            self.client.wait_for_workers(n, timeout=timeout)
        except TimeoutError:
            raise RuntimeError(f"{n} Dask workers did not join in {timeout} s:\n"
                               + "\n".join(f"--- {k}\n{self.log(k)}" for k in self.procs)) from None

    def addresses(self) -> dict[str, str]:
        """Worker name -> its address, as the scheduler knows them."""
        return {w["name"]: a for a, w in self.client.scheduler_info(n_workers=-1)["workers"].items()}

    def kill(self, name: str) -> None:
        """kill -9 one process (a worker dies mid-run)."""
        self.procs[name].send_signal(signal.SIGKILL)
        self.procs[name].wait(timeout=30)

    def log(self, name: str) -> str:
        path = self.folder / f"{name}.log"
        return path.read_text()[-3000:] if path.exists() else ""

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        for proc in reversed(list(self.procs.values())):    # workers first
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)

    def __enter__(self) -> "DaskProcs":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
