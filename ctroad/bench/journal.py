"""The bench's journal: one JSON line per finished run, written as each run ends.

A grid of hundreds of runs takes minutes to hours; the tables are written at the end.
So that a Ctrl-C, a crash or a closed terminal loses at most the runs in flight,
every finished run is appended to ``runs.jsonl`` in the output folder at once (one
line, flushed), and ``ctroad bench --resume`` reads it back and runs only the jobs it
does not hold. A line cut short by a kill is ignored on reading (that run is run
again), as is a line of another grid's job.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import TextIO

from ctroad.bench.grid import Job

JOURNAL = "runs.jsonl"


def job_key(job: Job) -> tuple:
    """What identifies a run of the grid (the scene as given: A..D or a file)."""
    return (job.scene, job.queue_size, job.seed, job.planner, job.params)


class Journal:
    """Append-only: ``with Journal(folder) as j: j.add(job, row)``."""

    def __init__(self, folder: Path, *, resume: bool):
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / JOURNAL
        self.done: dict[tuple, dict] = read(self.path) if resume else {}
        # Without --resume a new grid starts a new journal: old rows never mix in.
        self._file: TextIO = open(self.path, "a" if resume else "w", encoding="utf-8")
        if resume and self.path.stat().st_size and not self.path.read_bytes().endswith(b"\n"):
            self._file.write("\n")   # a line cut short by a kill: start the next one on its own line

    def pending(self, jobs: list[Job]) -> list[Job]:
        return [j for j in jobs if job_key(j) not in self.done]

    def rows_for(self, jobs: list[Job]) -> dict[Job, dict]:
        """The journal's rows of these jobs, relabelled for this grid's cells."""
        out = {}
        for j in jobs:
            row = self.done.get(job_key(j))
            if row is not None:
                out[j] = dict(row, scene=j.label or j.scene)
        return out

    def add(self, job: Job, row: dict) -> None:
        self._file.write(json.dumps({"job": list(job_key(job)), "row": row}) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "Journal":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read(path: Path) -> dict[tuple, dict]:
    """job key -> row, of every complete line (a later line of the same job wins)."""
    done: dict[tuple, dict] = {}
    if not path.exists():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            entry = json.loads(line)
            key, row = tuple(entry["job"]), entry["row"]
        except (ValueError, KeyError, TypeError):
            continue   # cut short by a kill, or not ours
        if isinstance(row, dict) and len(key) == 5:   # scene, |Q|, seed, planner, overrides
            done[key] = row
    return done
