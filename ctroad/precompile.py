"""What a fresh machine does once: compiling ctroad's numba kernels, said and shown.

numba compiles each kernel (:mod:`ctroad.collision.kernels` and the records they take,
the root's timing in :mod:`ctroad.planning.root_timing`, ...) on its first call and
keeps it in its on-disk cache
(``__pycache__`` beside the code, or ``NUMBA_CACHE_DIR``); a later process loads it in
well under a second. The first ``ctroad launch``, ``run`` or ``bench`` on a machine
would spend a minute or two compiling in silence, which reads as a hang. So they call
:func:`ensure_compiled` first: when the cache lacks a kernel it says so in one line,
compiles everything with a progress bar (one step per kernel, counted from the cache's
index files as numba writes them) and says how long it took. ``ctroad doctor`` does it
ahead of time.

The compile is driven through the public entry points every run goes through (a
:class:`~ctroad.session.world.World`'s ``checker.warm_up()`` and a global planner,
which loads the root's timing), never by calling a kernel with arguments of our own.
"""
from __future__ import annotations

import importlib
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from ctroad.progress import bar as progress_bar, is_terminal

#: What a run loads the kernels through: importing these imports every module of
#: ctroad's with a compiled function (found there, so no list of them is kept here).
ENTRY_MODULES = ("ctroad.session.world", "ctroad.planning.global_planner")
#: The scene whose world drives the compile (any scene loads every kernel).
SCENE = "A"
#: How often the bar looks at the cache while the compile runs (s).
POLL_S = 0.25


@dataclass(frozen=True)
class Kernel:
    """One compiled function: `name` (module.function) and numba's dispatcher for it."""

    name: str
    dispatcher: object

    @property
    def cache_dir(self) -> Path | None:
        """Where numba keeps it (None: numba found no writable place, and compiles it in
        every process)."""
        path = getattr(getattr(self.dispatcher, "_cache", None), "_cache_path", None)
        return Path(path) if path else None

    def cached(self) -> bool:
        """Whether the cache holds it for the source as it is now (numba's index file
        records the source file's time stamp and size: an index written for another
        version of the file loads empty)."""
        try:
            index = self.dispatcher._cache._cache_file._load_index()
        except AttributeError:    # no file cache: nothing could be said ahead of time
            return True
        return bool(index)


@dataclass
class CompileReport:
    """What :func:`ensure_compiled` did: `compiled` (the kernels the cache lacked, now
    compiled and cached), `still_missing` (those it could not cache), `seconds` spent."""

    compiled: list[str] = field(default_factory=list)
    still_missing: list[str] = field(default_factory=list)
    seconds: float = 0.0


def kernels() -> list[Kernel]:
    """Every numba function of ctroad's that numba compiles and caches on its own (an
    ``inline="always"`` one is compiled into its callers instead, one without a cache
    in every process), by module and name."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    for name in ENTRY_MODULES:
        importlib.import_module(name)
    found: dict[int, Kernel] = {}
    for module_name, module in sorted(sys.modules.items()):
        if module is None or not module_name.startswith("ctroad."):
            continue
        for value in vars(module).values():
            if (isinstance(value, Dispatcher) and id(value) not in found
                    and value.targetoptions.get("inline") != "always"
                    and not isinstance(getattr(value, "_cache", None), (NullCache, type(None)))):
                func = value.py_func
                found[id(value)] = Kernel(f"{func.__module__.rsplit('.', 1)[-1]}.{func.__qualname__}", value)
    return sorted(found.values(), key=lambda k: k.name)


def cache_place(of: list[Kernel]) -> str:
    """Where numba keeps `of`: the folder that holds all their caches ("" if it keeps
    none of them)."""
    dirs = [str(k.cache_dir) for k in of if k.cache_dir is not None]
    return os.path.commonpath(dirs) if dirs else ""


def missing(of: list[Kernel] | None = None) -> list[Kernel]:
    """The kernels (of `of`, default all) the cache lacks: a cold cache, or a source
    changed since it was compiled."""
    return [k for k in (kernels() if of is None else of) if not k.cached()]


def load_kernels() -> float:
    """Load every kernel (compiling what the cache lacks) through what a run does: a
    world's checker warmed up (every collision kernel) and a global planner (the root's
    timing). Returns the seconds it took."""
    from ctroad.planning.global_planner import GlobalPlanner
    from ctroad.session.world import World

    t0 = time.perf_counter()
    world = World.build(SCENE)
    world.checker.warm_up()
    GlobalPlanner(world.checker, world.params)
    return time.perf_counter() - t0


def ensure_compiled(stream: TextIO | None = None, *, who: str = "ctroad") -> CompileReport:
    """Compile and cache the kernels the cache lacks, saying so on `stream` (default
    stderr) with a progress bar; says nothing and costs a few milliseconds when the
    cache holds them all. `who` starts the lines (the command's name).

    Raises:
        DataFileError: the bundled scene or avatar cannot be read (a broken install).
    """
    stream = stream if stream is not None else sys.stderr
    todo = missing()
    report = CompileReport()
    if not todo:
        return report
    where = cache_place(todo) or "the cache"
    stream.write(f"{who}: compiling the collision kernels for this machine ({len(todo)} to compile, once: "
                 f"a minute or two on 2 cores; every later run loads them from {where}; "
                 f"`ctroad doctor` does this ahead of time)\n")
    stream.flush()
    t0 = time.perf_counter()
    done = threading.Event()

    tty = is_terminal(stream)

    def watch(bar) -> None:
        while not done.wait(POLL_S):
            step = len(todo) - len(missing(todo)) - bar.n
            if step:
                bar.update(step)
            elif tty:      # the clock keeps going on a terminal, so a long kernel does not look like a hang
                bar.refresh()

    with progress_bar(len(todo), "kernels", unit="kernel", stream=stream) as bar:
        watcher = threading.Thread(target=watch, args=(bar,), name="kernel-progress", daemon=True)
        watcher.start()
        try:
            load_kernels()
        finally:
            done.set()
            watcher.join()
        left = missing(todo)
        bar.update(len(todo) - len(left) - bar.n)
    report.seconds = time.perf_counter() - t0
    report.compiled = [k.name for k in todo if k not in left]
    report.still_missing = [k.name for k in left]
    stream.write(f"{who}: compiled {len(report.compiled)} kernels in {report.seconds:.0f} s"
                 + (f"; not cached: {', '.join(report.still_missing)} (each process will compile them)"
                    if left else "") + "\n")
    stream.flush()
    return report
