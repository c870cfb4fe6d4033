"""Fixtures for the viewer tests: one interactive graph and one headless browser per
module (the graph takes ~20 s to start on a small machine); both are killed at
teardown whatever the tests did."""
from __future__ import annotations

import json
import os
import re
import urllib.request

import pytest

from runtime.support import CTROAD, REPO, Launch, wait_until
from viewer.webdriver import Browser, available

URL_RE = re.compile(r"\[viewer\] info: open (http://127\.0\.0\.1:\d+/)")


def long_scene(tmp_path) -> str:
    """Scene C with a long time limit, so playback does not end (and respawn) mid-test."""
    text = (REPO / "scenes" / "scene_c.yaml").read_text()
    path = tmp_path / "scene_c_long.yaml"
    path.write_text(re.sub(r"(?m)^time_limit_s:.*$", "time_limit_s: 900", text))
    return str(path)


def status(url: str) -> dict:
    with urllib.request.urlopen(url + "status", timeout=10) as r:
        return json.loads(r.read())


class Graph:
    def __init__(self, launch: Launch, url: str) -> None:
        self.launch, self.url = launch, url

    def status(self) -> dict:
        return status(self.url)


@pytest.fixture(scope="session")
def graph(tmp_path_factory):
    """One interactive graph for every viewer test (the HTTP and the browser ones):
    starting it is most of their time."""
    tmp = tmp_path_factory.mktemp("viewer")
    env = dict(os.environ, CTROAD_RUNTIME_DIR=str(tmp / "rt"))
    argv = [*CTROAD, "launch", str(REPO / "launch" / "interactive.yaml"), "port:=0",
            f"scene:={long_scene(tmp)}", f"out:={tmp / 'out'}", "width:=480", "height:=360"]
    lg = Launch(argv, tmp / "launch.log", env)
    try:
        assert lg.wait_for(r"all \d+ nodes ready", timeout=120), lg.output()[-3000:]
        # the viewer prints its address when the graph starts, just after readiness
        assert lg.wait_for(URL_RE.pattern, timeout=30), lg.output()[-3000:]
        m = URL_RE.search(lg.output())
        assert m, lg.output()[-3000:]
        g = Graph(lg, m.group(1))
        # The first picture needs the renderer's EGL context: wait for one, and a state.
        assert wait_until(lambda: g.status()["frames_seq"] > 0 and g.status()["state"], 90, 0.5), \
            lg.output()[-3000:]
        yield g
    finally:
        lg.kill_everything()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    missing = available()
    if missing:
        pytest.skip(f"needs chromium and chromedriver (apt-get install -y chromium chromium-driver): {missing}")
    tmp = tmp_path_factory.mktemp("browser")
    b = Browser(tmp / "profile", tmp / "chromedriver.log")
    try:
        yield b
    finally:
        b.close()
