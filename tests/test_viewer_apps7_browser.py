"""The four interpolation apps in a real browser (Debian's chromium, Playwright, software
WebGL), on the built-in data only: each app is opened through the app switcher as a user
would, its characters are drawn inside the canvas, a control changes what is drawn, and an
exception in an app fails the test. One server and one page for the whole file."""

from __future__ import annotations

import time
from io import BytesIO

import numpy as np
import pytest

from animkit.viewer.browser import chromium_path
from conftest import browser_page, free_port

pytestmark = pytest.mark.skipif(
    chromium_path() is None, reason="needs Debian's chromium (.ci/run installs it)"
)

#: the apps' colours in the canvas, any shading (uint8 sRGB of _interp_common)
COLOURS = {
    "orange": lambda r, g, b: (r > 70) & (r - b > 45) & (g < 0.75 * r) & (g > b),  # not joints
    "blue": lambda r, g, b: (b > 110) & (b - r > 70) & (b - g > 35),
    "green": lambda r, g, b: (g > 90) & (g - r > 40) & (g - b > 35),
    "purple": lambda r, g, b: (r > 90) & (b > 110) & (r - g > 35) & (b - g > 55),
}


@pytest.fixture(scope="module")
def viewer():
    from animkit.viewer import start

    v = start(port=free_port(), test_mode=True)  # the built-in data, nothing to download
    yield v
    v.stop()


@pytest.fixture(scope="module")
def page(viewer):
    with browser_page(viewer.url) as pg:
        yield pg


@pytest.fixture(autouse=True)
def no_app_errors(viewer):
    """An exception in an app (kept in viewer.errors and shown in the page) fails the test.
    (Tracebacks through the apps' code only: viser's own thread races are the framework's.)"""
    before = len(viewer.errors)
    yield
    mine = [tb for tb in viewer.errors[before:] if "viewer/apps/" in tb.replace("\\", "/")]
    assert mine == [], "".join(mine)


def wait_for(cond, timeout=20.0, interval=0.25) -> bool:
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(interval)
    return False


def canvas(page) -> np.ndarray:
    from PIL import Image

    png = page.locator("canvas[data-engine]").first.screenshot()
    return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)


def mask(img, colour) -> np.ndarray:
    return COLOURS[colour](img[..., 0], img[..., 1], img[..., 2])


def pixels(page, colour) -> int:
    return int(mask(canvas(page), colour).sum())


def in_view(page, colours) -> str | None:
    """None when every colour has pixels and they lie inside the canvas, off its edges."""
    img = canvas(page)
    h, w = img.shape[:2]
    for c in colours:
        ys, xs = np.nonzero(mask(img, c))
        if len(xs) < 150:
            return f"{c}: only {len(xs)} pixels"
        lx, hx = np.percentile(xs, [0.1, 99.9])
        ly, hy = np.percentile(ys, [0.1, 99.9])
        if lx < 2 or ly < 2 or hx > w - 3 or hy > h - 3:
            box = f"x {lx:.0f}..{hx:.0f} y {ly:.0f}..{hy:.0f}"
            return f"{c}: box {box} touches the edge of the {w}x{h} canvas"
    return None


def pick_app(page, viewer, name):
    page.get_by_role("combobox", name="App", exact=True).click()
    page.get_by_role("option", name=name, exact=True).click()
    assert wait_for(lambda: viewer.app.name == name), name
    words = viewer.app.help.split("`")[1]  # the app's help names its library function
    assert wait_for(lambda: words in page.inner_text("body")), words


def set_slider(page, label, fraction):
    """Drag a viser slider's thumb to ``fraction`` of its track (as a user would)."""
    lab = page.locator("label", has_text=label).first
    root = page.locator(f"[id='{lab.get_attribute('for')}']")
    root.scroll_into_view_if_needed()  # the panel scrolls
    time.sleep(0.5)  # (smoothly)
    box = root.bounding_box()
    thumb = root.locator("[role=slider]").bounding_box()
    y = thumb["y"] + thumb["height"] / 2
    page.mouse.move(thumb["x"] + thumb["width"] / 2, y)
    page.mouse.down()
    page.mouse.move(box["x"] + fraction * box["width"], y, steps=8)
    page.mouse.up()


def pick_option(page, label, option):
    page.get_by_role("combobox", name=label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()


def paused(viewer):
    viewer.later(viewer.set_playing, False, delay=0.0)
    assert wait_for(lambda: not viewer.playing)


def settled(page, cond, timeout=20.0):
    """``cond(page)`` holds (the camera eases and software WebGL draws a few frames)."""
    return wait_for(lambda: cond(page), timeout=timeout, interval=0.4)


def test_posture_interpolation(page, viewer):
    pick_app(page, viewer, "Posture interpolation")
    app = viewer.app
    paused(viewer)  # still postures (and less for software WebGL to draw)
    assert settled(page, lambda p: in_view(p, ("orange", "blue")) is None), in_view(
        page, ("orange", "blue")
    )
    orange0, blue0 = pixels(page, "orange"), pixels(page, "blue")
    mid0 = app.views["mid"].positions.copy()
    set_slider(page, "Weight w", 0.99)  # the middle figure becomes B: blue, B's pose
    assert wait_for(lambda: app.weight > 0.9), app.weight
    assert np.abs(app.views["mid"].positions - mid0).max() > 0.05
    assert settled(page, lambda p: pixels(p, "blue") > blue0 * 1.3), (blue0, pixels(page, "blue"))
    assert pixels(page, "orange") < orange0 * 0.8
    # the averaging mode: four postures and their Karcher mean, all in view
    pick_option(page, "Mode", "Average of several (Karcher)")
    assert wait_for(lambda: "mean" in app.views)
    assert settled(page, lambda p: in_view(p, ("orange", "blue", "green", "purple")) is None), (
        in_view(page, ("orange", "blue", "green", "purple"))
    )
    pick_option(page, "Mode", "Two postures")
    assert wait_for(lambda: "mid" in app.views)


def test_keyframe_playback(page, viewer):
    pick_app(page, viewer, "Keyframe playback")
    app = viewer.app
    paused(viewer)
    colours = ("orange", "blue", "purple")  # keyframes, mocap, key postures
    assert settled(page, lambda p: in_view(p, colours) is None), in_view(page, colours)
    assert "keys" in page.inner_text("body")
    pick_option(page, "Interpolation", "step")
    assert wait_for(lambda: app.km.interpolation == "step")
    assert wait_for(lambda: "step: largest joint error" in page.inner_text("body"))
    pick_option(page, "Show (D)", "mocap only")
    assert settled(page, lambda p: pixels(p, "orange") < 60 and pixels(p, "blue") > 300), (
        pixels(page, "orange"),
        pixels(page, "blue"),
    )
    pick_option(page, "Show (D)", "keyframes, mocap and keys")
    assert settled(page, lambda p: in_view(p, colours) is None)
    viewer.later(viewer.set_playing, True, delay=0.0)


def test_motion_interpolation(page, viewer):
    pick_app(page, viewer, "Motion interpolation")
    app = viewer.app
    colours = ("orange", "blue", "green")  # the blend and the two inputs beside it
    assert settled(page, lambda p: in_view(p, colours) is None), in_view(page, colours)
    d0 = app.player.action.clip.duration
    set_slider(page, "Weight w", 0.99)
    assert wait_for(lambda: app.weight > 0.9), app.weight
    assert app.player.action.clip.duration != d0
    assert wait_for(lambda: f"w = {app.weight:.2f}" in page.inner_text("body"))
    paused(viewer)
    green = pixels(page, "green")
    page.get_by_role("checkbox", name="Show the inputs").click()
    assert wait_for(lambda: not app.show_inputs)
    assert settled(page, lambda p: pixels(p, "green") < 0.2 * green and pixels(p, "orange") > 300)
    page.get_by_role("checkbox", name="Show the inputs").click()
    assert wait_for(lambda: app.show_inputs)


def test_multiple_motion_interpolation(page, viewer):
    pick_app(page, viewer, "Multiple-motion interpolation")
    app = viewer.app
    assert settled(page, lambda p: in_view(p, ("orange",)) is None), in_view(page, ("orange",))
    w0 = app.weights().copy()
    pose0 = app.view.positions.copy()
    paused(viewer)
    set_slider(page, "speed (m/s)", 0.97)  # towards the run
    assert wait_for(lambda: app.weights()[2] > w0[2] + 0.2), (w0, app.weights())
    assert np.abs(app.view.positions - pose0).max() > 0.02
    text = page.inner_text("body")
    assert wait_for(
        lambda: (
            f"run **{app.weights()[2]:.2f}" in page.inner_text("body")
            or f"run {app.weights()[2]:.2f}" in page.inner_text("body")
        )
    ), text[-800:]
    assert settled(page, lambda p: in_view(p, ("orange",)) is None), in_view(page, ("orange",))
    viewer.later(viewer.set_playing, True, delay=0.0)
