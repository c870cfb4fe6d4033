"""A second host on this machine, for tests across hosts: a Linux network namespace
joined to this one by a veth pair.

    from tests.netns import second_host          # the fixture; or SecondHost as a context manager

    def test_across(second_host):
        proc = subprocess.Popen(second_host.cmd([sys.executable, "-m", "..."]))   # runs over there
        ...  # it reaches us at second_host.here, we reach it at second_host.there

Each namespace and veth name carries this process's pid, and its /30 subnet is picked
from unused ones, so tests of several checkouts on one machine run side by side. The
namespace is removed on the way out, every process still in it killed first, whatever
the test did; one left by a killed test run (its pid gone) is removed by the next.
Where namespaces cannot be made (not Linux, no `ip`, not root, no permission) the
fixture skips, saying why.
"""
from __future__ import annotations

import ipaddress
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from itertools import count
from pathlib import Path

import pytest

PREFIX = "ctr"                  # namespace ctr<pid>n<k>, veth ctr<pid>h<k> / ctr<pid>p<k> (15 chars at most)
SUBNETS = ipaddress.ip_network("10.213.0.0/16")
_serial = count()


def _ip(*argv: str, ns: str | None = None, check: bool = True) -> subprocess.CompletedProcess:
    cmd = ["ip", *argv] if ns is None else ["ip", "netns", "exec", ns, "ip", *argv]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    if check and r.returncode:
        raise OSError(f"{' '.join(cmd)}: {r.stderr.strip() or f'exit {r.returncode}'}")
    return r


def unavailable() -> str | None:
    """Why no network namespace can be made here, or None."""
    if not sys.platform.startswith("linux"):
        return f"network namespaces are Linux's (this is {sys.platform})"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) to make network namespaces with"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    probe = f"{PREFIX}{os.getpid()}probe"[:15]
    r = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if r.returncode:
        return f"`ip netns add` fails here: {r.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def remove_stale() -> None:
    """Remove namespaces (and their veth pairs) that test runs now gone left behind."""
    for line in _ip("netns", "list", check=False).stdout.splitlines():
        m = re.match(rf"({PREFIX}(\d+)n\d+)\b", line)
        if m and not Path(f"/proc/{m.group(2)}").exists():   # its test run is gone
            _kill_inside(m.group(1))
            subprocess.run(["ip", "netns", "del", m.group(1)], capture_output=True)


def _kill_inside(ns: str) -> None:
    pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
    for pid in map(int, pids):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + 5
    while pids and time.monotonic() < deadline and \
            subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split():
        time.sleep(0.05)


def _free_subnet() -> ipaddress.IPv4Network:
    used = _ip("-o", "-4", "addr", "show").stdout
    taken = {ipaddress.ip_interface(a).network for a in re.findall(r"inet (\S+)", used)}
    blocks = list(SUBNETS.subnets(new_prefix=30))
    start = os.getpid() % len(blocks)
    for block in blocks[start:] + blocks[:start]:
        if not any(block.overlaps(t) for t in taken):
            return block
    raise OSError(f"no free /30 in {SUBNETS}")


class SecondHost:
    """A network namespace joined to this one by a veth pair: ``here`` is this side's
    address, ``there`` the namespace's (IPv4 strings, one /30); the namespace has its own
    loopback. ``with SecondHost() as host:`` makes it and removes it.

    Raises (on entering):
        OSError: an `ip` command failed (the message has its output).
    """

    def __init__(self):
        k = next(_serial)
        self.name = f"{PREFIX}{os.getpid()}n{k}"
        self.veth_here, self.veth_there = f"{PREFIX}{os.getpid()}h{k}", f"{PREFIX}{os.getpid()}p{k}"
        self.here = self.there = ""

    def __enter__(self) -> "SecondHost":
        remove_stale()
        subnet = _free_subnet()
        a, b = list(subnet.hosts())
        self.here, self.there = str(a), str(b)
        try:
            _ip("netns", "add", self.name)
            _ip("link", "add", self.veth_here, "type", "veth", "peer", "name", self.veth_there)
            _ip("link", "set", self.veth_there, "netns", self.name)
            _ip("addr", "add", f"{a}/30", "dev", self.veth_here)
            _ip("link", "set", self.veth_here, "up")
            _ip("addr", "add", f"{b}/30", "dev", self.veth_there, ns=self.name)
            _ip("link", "set", self.veth_there, "up", ns=self.name)
            _ip("link", "set", "lo", "up", ns=self.name)
        except BaseException:
            self.remove()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.remove()

    def cmd(self, argv: list[str]) -> list[str]:
        """`argv` as run inside the namespace (`ip netns exec` execs it: the pid a Popen
        of it gets is the program's own)."""
        return ["ip", "netns", "exec", self.name, *map(str, argv)]

    def cut(self) -> None:
        """Cut the link (this side's end down): the namespace's processes keep running."""
        _ip("link", "set", self.veth_here, "down")

    def mend(self) -> None:
        _ip("link", "set", self.veth_here, "up")

    def remove(self) -> None:
        """Kill what runs inside, remove the veth pair and the namespace (idempotent)."""
        if self.name in _ip("netns", "list", check=False).stdout.split():
            _kill_inside(self.name)
            subprocess.run(["ip", "netns", "del", self.name], capture_output=True)
        subprocess.run(["ip", "link", "del", self.veth_here], capture_output=True)   # gone with the namespace, mostly


@pytest.fixture
def second_host():
    """A :class:`SecondHost` for one test; skips with the reason where none can be made."""
    reason = unavailable()
    if reason:
        pytest.skip(f"no second host: {reason}")
    with SecondHost() as host:
        yield host
