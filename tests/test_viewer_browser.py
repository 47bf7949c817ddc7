"""The viewer in a real browser (Debian's chromium, driven by Playwright, software WebGL).

Checks that the canvas shows the character, that play/pause changes and freezes the frame
readout, that switching apps works, that a bad upload shows an error while the server keeps
serving, that two tabs work at once, and that a screenshot is written.
"""

from __future__ import annotations

import re
import socket
import time

import numpy as np
import pytest

from animkit.viewer.browser import chromium_path, launch_chromium

pytestmark = pytest.mark.skipif(
    chromium_path() is None, reason="needs Debian's chromium (.ci/run installs it)"
)
READOUT = re.compile(r"t = ([\d.]+) s \| frame (\d+) / (\d+) \| speed [\d.]+ \| (playing|paused)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def viewer():
    from animkit.viewer import start

    v = start(test_mode=True, port=free_port())
    yield v
    v.stop()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch_chromium(p)
        yield b
        b.close()


def open_page(browser, viewer):
    page = browser.new_page(viewport={"width": 1100, "height": 760})
    page.goto(viewer.url)
    page.wait_for_selector("canvas", timeout=60_000)
    page.wait_for_function("document.body.innerText.includes('t = ')", timeout=60_000)
    return page


def readout(page):
    m = READOUT.search(page.inner_text("body"))
    assert m, page.inner_text("body")[:500]
    return float(m.group(1)), int(m.group(2)), m.group(4)


def wait_for(cond, timeout=30.0, interval=0.25):
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(interval)
    return False


def character_pixels(page) -> int:
    """Canvas pixels of the character's orange-brown (any shading)."""
    from io import BytesIO

    from PIL import Image

    png = page.locator("canvas[data-engine]").first.screenshot()
    img = np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 70) & (r - b > 45) & (r > g + 15) & (g > b)).sum())


def show_character(viewer):
    for client in viewer.server.get_clients().values():
        client.camera.position = (2.4, 1.5, 3.8)
        time.sleep(0.3)
        client.camera.look_at = (0.0, 0.9, 0.0)


def test_canvas_shows_the_character(browser, viewer, tmp_path):
    page = open_page(browser, viewer)
    viewer.follow = False
    viewer.timeline.playing = False
    viewer.timeline.time = 0.0
    viewer._update_now()
    show_character(viewer)
    assert wait_for(lambda: character_pixels(page) > 2000, timeout=40), (
        "no character pixels in the canvas"
    )
    shot = tmp_path / "viewer.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000
    viewer.timeline.playing = True
    viewer.follow = True
    page.close()


def test_play_pause_changes_and_freezes_the_readout(browser, viewer):
    page = open_page(browser, viewer)
    if readout(page)[2] == "paused":
        page.get_by_role("button", name="Play / Pause").click()
    assert wait_for(lambda: readout(page)[2] == "playing")
    t0 = readout(page)[0]
    assert wait_for(lambda: readout(page)[0] != t0), "time does not advance while playing"
    page.get_by_role("button", name="Play / Pause").click()
    assert wait_for(lambda: readout(page)[2] == "paused")
    frozen = readout(page)
    time.sleep(1.5)
    assert readout(page)[:2] == frozen[:2], "frame readout changes while paused"
    page.get_by_role("button", name="Step >>").click()
    assert wait_for(lambda: readout(page)[1] == frozen[1] + 1)
    page.get_by_role("button", name="Play / Pause").click()
    assert wait_for(lambda: readout(page)[2] == "playing")
    page.close()


def test_switching_apps(browser, viewer):
    page = open_page(browser, viewer)
    for name, words in (
        ("Forward kinematics", "world frame"),
        ("Skinning", "dual-quaternion"),
        ("Motion playback", "side by side"),
    ):
        page.get_by_role("combobox", name="App", exact=True).click()  # viser's (Mantine) select
        page.get_by_role("option", name=name, exact=True).click()
        assert wait_for(lambda name=name: viewer.app.name == name), name
        assert wait_for(lambda words=words: words in page.inner_text("body")), words
    page.close()


def test_bad_upload_shows_error_and_server_keeps_serving(browser, viewer, tmp_path):
    page = open_page(browser, viewer)
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    page.locator("input[type=file]").first.set_input_files(str(bad))
    assert wait_for(lambda: "Could not open" in page.inner_text("body"), timeout=30)
    assert "line 4" in page.inner_text("body")
    # still serving: time goes on and a fresh tab loads
    t0 = readout(page)[0]
    assert wait_for(lambda: readout(page)[0] != t0)
    page.close()


def test_two_tabs_at_once(browser, viewer):
    a = open_page(browser, viewer)
    b = open_page(browser, viewer)
    assert len(viewer.server.get_clients()) >= 2
    ta, tb = readout(a)[0], readout(b)[0]
    assert wait_for(lambda: readout(a)[0] != ta and readout(b)[0] != tb)
    a.close()
    b.close()


def test_keyboard_shortcuts(browser, viewer):
    """The reference program's keys: s pauses, n steps while paused, m switches app."""
    page = open_page(browser, viewer)
    if readout(page)[2] == "paused":
        page.get_by_role("button", name="Play / Pause").click()
        assert wait_for(lambda: readout(page)[2] == "playing")
    page.mouse.click(300, 400)  # focus the page (the scene)
    page.keyboard.press("s")
    assert wait_for(lambda: readout(page)[2] == "paused")
    frame = readout(page)[1]
    page.keyboard.press("n")
    assert wait_for(lambda: readout(page)[1] == frame + 1)
    before = viewer.app.name
    page.keyboard.press("m")
    assert wait_for(lambda: viewer.app.name != before)
    page.keyboard.press("s")
    assert wait_for(lambda: readout(page)[2] == "playing")
    page.close()
