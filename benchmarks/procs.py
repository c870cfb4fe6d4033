"""What the benchmarks read about the processes of a running launch."""
from __future__ import annotations

from pathlib import Path


def rss_kib(pid: int) -> int | None:
    """The resident set size of `pid` (KiB), or None once it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None
