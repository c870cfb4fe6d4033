"""The viewer in a real headless chromium: drive with the arrow key, watch it move."""
from __future__ import annotations

import io
import os
import shutil
import time

import numpy as np
from PIL import Image

from runtime.support import wait_until

STATE_JS = "return window.viewer && window.viewer.state"
LOADED_JS = ("const i = document.getElementById('view');"
             "return window.viewer && window.viewer.states > 5 && i.complete && i.naturalWidth > 0;")


def png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def keep(tmp_path, name: str, data: bytes) -> None:
    """Save a screenshot; copied to $CTROAD_VIEWER_SHOTS too, to look at after the run."""
    (tmp_path / name).write_bytes(data)
    if os.environ.get("CTROAD_VIEWER_SHOTS"):
        os.makedirs(os.environ["CTROAD_VIEWER_SHOTS"], exist_ok=True)
        shutil.copy(tmp_path / name, os.path.join(os.environ["CTROAD_VIEWER_SHOTS"], name))


def open_page(browser, graph) -> None:
    browser.get(graph.url)
    assert browser.wait_for(LOADED_JS, 30), "page never showed a picture and states"


def distance(browser) -> float:
    return browser.script(STATE_JS)["distance"]


def test_holding_up_walks_the_avatar_and_changes_the_picture(graph, browser, tmp_path):
    open_page(browser, graph)
    d0 = distance(browser)
    before = browser.screenshot("#view")
    browser.hold_key("up", 2.0)
    # The key frames walked must reach the page's state: 2 s at 1 m/s is up to 2 m.
    assert wait_until(lambda: distance(browser) > d0 + 0.3, 15, 0.2), (d0, distance(browser))
    assert graph.status()["state"]["distance"] > d0 + 0.3       # the bus agrees with the page
    after = browser.screenshot("#view")
    keep(tmp_path, "before.png", before)
    keep(tmp_path, "after.png", after)
    a, b = png(before), png(after)
    assert a.shape == b.shape
    assert np.abs(a - b).mean() > 1.0, "the picture did not change while the avatar walked"
    # Released: the avatar stops (the queue plays out what was committed, then holds).
    def still() -> bool:
        d1 = distance(browser)
        time.sleep(1.0)
        return abs(distance(browser) - d1) < 0.02
    assert wait_until(still, 20, 0.1), "the avatar kept walking after the key was released"


def test_screenshot_shows_avatar_and_obstacles(graph, browser, tmp_path):
    open_page(browser, graph)
    shot = browser.screenshot()
    keep(tmp_path, "page.png", shot)
    view = png(browser.screenshot("#view"))
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    # Skin (hands, head: warm, B/R ~0.7) and the blue boxes (R/B ~0.5) in the renderer's
    # colours (ctroad.render.scene_view.COLOURS), shaded; the sky is bluish but R/B ~0.8.
    skin = (r > 110) & (r - b > 25) & (b > 0.5 * r) & (g < r)
    boxes = (b > 70) & (r < 0.65 * b) & (g < 0.9 * b)
    assert skin.sum() > 30, f"no avatar skin in the picture ({skin.sum()} px)"
    assert boxes.sum() > 300, f"no obstacle boxes in the picture ({boxes.sum()} px)"


def test_panel_shows_clock_flow_queue_and_latency_plot(graph, browser):
    open_page(browser, graph)
    browser.hold_key("up", 1.0)  # planning calls to plot
    assert browser.wait_for("return window.viewer.calls.length > 0", 20), "no planning call reached the plot"
    panel = browser.script("""
        const t = id => document.getElementById(id).textContent;
        const c = document.getElementById('plot'), px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let ink = 0; for (let i = 3; i < px.length; i += 4) ink += px[i] > 0;
        return {clock: t('clock'), flow: t('flow'), queue: t('queue'), ink, call: window.viewer.calls[0]};""")
    assert panel["clock"].endswith(" s") and float(panel["clock"].split()[0]) > 0
    assert panel["flow"] in ("plan", "play", "reset")
    assert panel["queue"].strip().endswith("/ 5")
    assert panel["ink"] > 50, "the latency plot is blank"
    call = panel["call"]
    assert call["latency_ms"] > 0 and call["slack_ms"] >= 0


def test_two_browsers_tabs_get_the_same_stream(graph, browser):
    open_page(browser, graph)
    browser.script("window.open(arguments[0], 'second')", graph.url)
    assert wait_until(lambda: graph.status()["streams"] >= 4, 20, 0.2), graph.status()  # 2 x (mjpeg + events)
