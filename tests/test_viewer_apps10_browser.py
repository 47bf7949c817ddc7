"""The motion transition, motion deformation and retargeting apps in a real browser (Debian's
chromium, Playwright, software WebGL), on the built-in data only: each app is opened through the
app switcher as a user would, its characters are drawn inside the canvas, a key press or a click
changes what is drawn, and an exception in an app fails the test. One server and one page for
the whole file."""

from __future__ import annotations

import time

import numpy as np
import pytest

from animkit.viewer.browser import chromium_path
from conftest import browser_page, free_port
from test_viewer_apps7_browser import (
    canvas,
    in_view,
    paused,
    pick_app,
    pick_option,
    pixels,
    settled,
    wait_for,
)

pytestmark = pytest.mark.skipif(
    chromium_path() is None, reason="needs Debian's chromium (.ci/run installs it)"
)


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
    """An exception in an app (kept in viewer.errors and shown in the page) fails the test."""
    before = len(viewer.errors)
    yield
    mine = [tb for tb in viewer.errors[before:] if "viewer/apps/" in tb.replace("\\", "/")]
    assert mine == [], "".join(mine)


def changed(before: np.ndarray, page) -> int:
    """Canvas pixels that changed (any channel by more than 40) since ``before``."""
    now = canvas(page)
    if now.shape != before.shape:
        return now.shape[0] * now.shape[1]
    return int((np.abs(now - before).max(axis=-1) > 40).sum())


def focus_scene(page) -> None:
    """Give the page the keyboard focus without clicking the scene (a click is an input)."""
    page.locator("canvas[data-engine]").first.focus()
    page.evaluate("document.activeElement && document.activeElement.blur()")


def test_motion_transition(page, viewer):
    pick_app(page, viewer, "Motion transition")
    app = viewer.app
    viewer.later(viewer.set_playing, True, delay=0.0)
    assert settled(page, lambda p: in_view(p, ("orange",)) is None), in_view(page, ("orange",))
    assert wait_for(lambda: "class='now all'" in viewer.strip.content)
    # the strip in the page: a current-time line across its rows, blend intervals as bands
    strip = page.locator("svg.animkit-timeline")
    assert wait_for(lambda: strip.locator("line.all").count() == 1)
    assert strip.locator("rect.span").count() >= 3
    blue0 = pixels(page, "blue")
    # a click in the scene queues the next clip in cycle (the run, drawn blue)
    box = page.locator("canvas[data-engine]").first.bounding_box()
    page.mouse.click(box["x"] + 0.1 * box["width"], box["y"] + 0.9 * box["height"])
    assert wait_for(lambda: app.seq.current_index == 1 or app.seq.queued == [1], timeout=15)
    assert wait_for(lambda: app.seq.current_index == 1, timeout=15)
    assert settled(page, lambda p: pixels(p, "blue") > blue0 + 2000), (blue0, pixels(page, "blue"))
    assert wait_for(lambda: "Playing **run (blue)**" in app.info.content)
    # keys: 3 queues the slow walk, Up the next in cycle after it, D the mode
    focus_scene(page)
    page.keyboard.press("3")
    assert wait_for(lambda: 2 in app.seq.queued or app.seq.current_index == 2), app.seq
    page.keyboard.press("ArrowUp")
    asked = lambda: [int(j[2]) for j in app.journal if j[1] == "queue"]  # noqa: E731
    assert wait_for(lambda: asked()[-1:] == [0]), app.journal  # Up after the slow walk: walk
    page.keyboard.press("d")
    assert wait_for(lambda: app.mode == "connection")
    assert wait_for(lambda: "Connection (no blend)" in page.inner_text("body"))
    pick_option(page, "Mode (D)", "Transition (crossfade)")
    assert wait_for(lambda: app.mode == "transition")


def test_motion_deformation(page, viewer):
    pick_app(page, viewer, "Motion deformation")
    app = viewer.app
    paused(viewer)
    viewer.later(viewer.seek, app.key_time, delay=0.0)
    assert settled(page, lambda p: in_view(p, ("orange",)) is None), in_view(page, ("orange",))
    time.sleep(1.0)
    both = canvas(page)
    # D: the deformed alone (the white original goes), then the original alone
    focus_scene(page)
    page.keyboard.press("d")
    assert wait_for(lambda: app.show == "deformed")
    assert settled(page, lambda p: changed(both, p) > 5000), changed(both, page)
    page.keyboard.press("d")
    assert wait_for(lambda: app.show == "original")
    assert settled(page, lambda p: pixels(p, "orange") < 100), pixels(page, "orange")
    page.keyboard.press("d")
    assert wait_for(lambda: app.show == "both")
    # space: editing the key posture; a drag of the gizmo (its callback) moves the hand
    page.keyboard.press("Space")
    assert wait_for(lambda: app.editing and app.gizmo is not None)
    assert wait_for(lambda: "Editing the key posture" in page.inner_text("body"))
    hand0 = app.deformed_player.view.positions[app.effector].copy()
    target = app.effector_position() + np.array([0.0, 0.25, 0.0])
    viewer.later(app.gizmo.on_change, target, app.gizmo.wxyz, "update", delay=0.0)
    assert wait_for(lambda: np.linalg.norm(app.effector_position() - target) < 5e-3)
    assert np.linalg.norm(app.deformed_player.view.positions[app.effector] - hand0) > 0.1
    assert wait_for(lambda: "IK error" in page.inner_text("body"))
    # Save BVH: written, and the page says where
    page.get_by_role("button", name="Save BVH").click()
    assert wait_for(lambda: app.saved is not None, timeout=15)
    assert wait_for(lambda: "punch_deformed" in page.inner_text("body"))
    page.keyboard.press("Space")
    assert wait_for(lambda: not app.editing and viewer.playing)


def test_retargeting(page, viewer):
    pick_app(page, viewer, "Retargeting")
    app = viewer.app
    paused(viewer)
    # the source in blue; the made-up target is a bare skeleton (its bones are blue too)
    assert settled(page, lambda p: in_view(p, ("blue",)) is None), in_view(page, ("blue",))
    assert wait_for(lambda: "Bone directions: mean error" in page.inner_text("body"))
    pose0 = app.target_player.view.positions.copy()
    pick_option(page, "Target joint", "mixamorig:LeftForeArm")
    assert wait_for(lambda: app.source_dd.value == "left_forearm")
    time.sleep(0.5)
    pick_option(page, "Driven by", "(not mapped)")
    assert wait_for(lambda: "left_forearm" not in app.mapping, timeout=15)
    assert wait_for(lambda: "20 joints mapped" in page.inner_text("body"))
    j = app.target.index("mixamorig:LeftHand")
    assert np.linalg.norm(app.target_player.view.positions[j] - pose0[j]) > 0.02
    focus_scene(page)
    page.keyboard.press("g")  # guess again
    assert wait_for(lambda: app.mapping.get("left_forearm") == "mixamorig:LeftForeArm")
    assert wait_for(lambda: "21 joints mapped" in page.inner_text("body"))
    viewer.later(viewer.set_playing, True, delay=0.0)
