"""Where running graphs announce their bus, so CLI tools and stray nodes can find it.

Each launcher writes ``<runtime dir>/graphs/<launcher pid>.json`` and removes it on
exit; files whose launcher is gone are ignored (and cleaned). The runtime dir is
``$CTROAD_RUNTIME_DIR``, else ``/tmp/ctroad-<uid>``.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ctroad import CtroadError
from ctroad.runtime.bus import BusAddress


class GraphNotFound(CtroadError):
    """No running graph, or several and none chosen."""


@dataclass(frozen=True)
class GraphInfo:
    pid: int
    launch_file: str
    bus: BusAddress
    path: Path


def runtime_dir() -> Path:
    return Path(os.environ.get("CTROAD_RUNTIME_DIR") or f"/tmp/ctroad-{os.getuid()}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def graph_file(pid: int) -> Path:
    """Where launcher `pid` announces its graph."""
    return runtime_dir() / "graphs" / f"{pid}.json"


def announce(launch_file: str, bus: BusAddress) -> Path:
    """Write this launcher's graph file; returns its path."""
    path = graph_file(os.getpid())
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"pid": os.getpid(), "launch_file": launch_file,
                               "pub": bus.pub, "sub": bus.sub, "secret_file": bus.secret_file}))
    tmp.replace(path)  # atomic: readers never see half a file
    return path


def running_graphs() -> list[GraphInfo]:
    """Graphs whose launcher is alive, oldest pid first."""
    d = runtime_dir() / "graphs"
    out = []
    for p in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            j = json.loads(p.read_text())
            info = GraphInfo(int(j["pid"]), str(j["launch_file"]), BusAddress(j["pub"], j["sub"], str(j.get("secret_file", ""))), p)
        except (OSError, ValueError, KeyError):
            continue
        if _alive(info.pid):
            out.append(info)
        else:
            p.unlink(missing_ok=True)  # launcher died without cleaning up (SIGKILL)
    return sorted(out, key=lambda g: g.pid)


def find_graph(pid: int | None = None) -> GraphInfo:
    """The running graph of launcher `pid`, or the only one running.

    Raises:
        GraphNotFound: none running, `pid` not among them, or several and no `pid`.
    """
    graphs = running_graphs()
    if pid is not None:
        for g in graphs:
            if g.pid == pid:
                return g
        raise GraphNotFound(f"no running graph with launcher pid {pid}")
    if not graphs:
        raise GraphNotFound(f"no running graph found under {runtime_dir()} "
                            "(start one with `ctroad launch FILE`)")
    if len(graphs) > 1:
        listing = ", ".join(f"{g.pid} ({g.launch_file})" for g in graphs)
        raise GraphNotFound(f"several graphs are running: {listing}; pick one with --graph PID")
    return graphs[0]
