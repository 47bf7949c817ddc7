"""The IK app in a real browser (Debian's chromium, driven by Playwright, software WebGL): it
opens through the app switcher, a real click on a joint makes it the end effector, a real
shift-click picks the base, moving the target (through the callback a gizmo drag fires) brings
the effector onto it with the page's error readout below 1 mm, the character stays in view,
and no exception is raised in the app."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animkit.viewer.browser import chromium_path
from conftest import browser_page, free_port
from test_viewer_browser import framing_problem, pick_app, wait_for

pytestmark = pytest.mark.skipif(
    chromium_path() is None, reason="needs Debian's chromium (.ci/run installs it)"
)
APP = "Inverse kinematics"


@pytest.fixture(scope="module")
def viewer():
    from animkit.viewer import start

    v = start(["builtin:walk"], test_mode=True, port=free_port())
    yield v
    v.stop()


@pytest.fixture(scope="module")
def page(viewer):
    with browser_page(viewer.url) as pg:
        yield pg


def joint_pixel(page, viewer, j):
    """Page coordinates of joint ``j``'s centre, from the tab's own camera (OpenCV
    convention, as viser reports it)."""
    client = max(viewer.server.get_clients().values(), key=lambda c: c.client_id)
    cam = client.camera
    w, x, y, z = cam.wxyz
    p = (
        Rotation.from_quat([x, y, z, w])
        .inv()
        .apply(viewer.app.player.view.positions[j] - np.asarray(cam.position))
    )
    f = cam.image_height / 2 / np.tan(cam.fov / 2)
    u = cam.image_width / 2 + f * p[0] / p[2]
    v = cam.image_height / 2 + f * p[1] / p[2]
    box = page.locator("canvas[data-engine]").first.bounding_box()
    scale = box["width"] / cam.image_width
    return box["x"] + u * scale, box["y"] + v * scale


def error_mm(page) -> float | None:
    m = re.search(r"error ([\d.]+) mm", page.inner_text("body"))
    return float(m.group(1)) if m else None


def test_pick_drag_and_reach(page, viewer, tmp_path):
    pick_app(page, viewer, APP)  # the switcher, as a user would
    assert wait_for(lambda: "End effector" in page.inner_text("body"))
    app = viewer.app
    names = app.rest.skeleton.names
    time.sleep(2.5)  # the camera settles (nothing moves in this app)
    hand = names.index("left_hand")
    page.mouse.click(*joint_pixel(page, viewer, hand))
    assert wait_for(lambda: app.effector == hand, timeout=15), "no joint picked"
    assert wait_for(lambda: "End effector **left_hand**" in app.info_md.content)
    chest = names.index("chest")
    page.keyboard.down("Shift")
    page.mouse.click(*joint_pixel(page, viewer, chest))
    page.keyboard.up("Shift")
    assert wait_for(lambda: app.base == chest, timeout=15), "shift-click did not set the base"
    assert app.effector == hand
    # a reachable target: the hand where a bent elbow (60 degrees) puts it
    from animkit.kinematics import forward_kinematics
    from animkit.motion import Posture

    r = np.array(app.rest.rotations)
    r[names.index("left_forearm")] = np.roll(
        Rotation.from_rotvec([0.0, -np.deg2rad(60.0), 0.0]).as_quat(), 1
    )
    bent = Posture(app.rest.skeleton, r, app.rest.root_position)
    target = app.to_display(forward_kinematics(bent).positions[hand])
    viewer.later(app.gizmos["target"].on_change, target, app.target_wxyz, "update", delay=0.0)
    assert wait_for(lambda: (e := error_mm(page)) is not None and e < 1.0, timeout=120), (
        page.inner_text("body")[-800:]
    )
    got = app.to_display(forward_kinematics(app.posture).positions[hand])
    assert np.linalg.norm(got - target) < 1e-3
    time.sleep(2.0)  # the camera eases; then the character must be in view
    problem = framing_problem(page)
    if problem:
        page.screenshot(path=str(tmp_path / "ik.png"))
    assert problem is None, problem
    assert not viewer.errors, viewer.errors[-1]
