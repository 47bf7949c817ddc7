"""The IK app's logic without a browser: picking the effector and base, every solver reaching a
reachable target through the gizmo's callback, orientation targets, reset, pinned hands and
feet, and FABRIK's joint points. Positions are checked against forward kinematics written
here with scipy (not the library's own), targets made by that FK from postures within the
built-in humanoid's limits, so they are reachable."""

from __future__ import annotations

import re
import socket

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animkit.ik import METHODS
from animkit.viewer import start
from animkit.viewer.apps.inverse_kinematics import MODES, limb_ends

APP = "Inverse kinematics"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def viewer():
    v = start([], port=free_port(), test_mode=True, threaded=False)
    v.switch_app(APP)
    v.tick(1 / 30)
    yield v
    v.stop()


def rot(q) -> Rotation:
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def fk(posture) -> tuple[np.ndarray, list[Rotation]]:
    """World joint positions and rotations, composed joint by joint with scipy."""
    sk = posture.skeleton
    n = len(sk)
    pos = np.zeros((n, 3))
    world: list[Rotation] = []
    for j in range(n):
        p = int(sk.parents[j])
        r = rot(posture.rotations[j])
        if p < 0:
            world.append(r)
            pos[j] = posture.root_position
        else:
            world.append(world[p] * r)
            off = sk.offsets[j] if posture.translations is None else posture.translations[j]
            pos[j] = pos[p] + world[p].apply(np.array(off, dtype=float))
    return pos, world


def display(app, p):
    return np.asarray(p) * app.scale + app.player.view.offset


def bent(app, side: str, shoulder=(-30.0, 20.0), elbow=60.0):
    """The rest posture with one arm turned at the shoulder and bent at the elbow (within
    the humanoid's limits: the upper arm is free, the forearm hinge bends 0..150 degrees)."""
    from animkit.motion import Posture

    sk = app.rest.skeleton
    r = np.array(app.rest.rotations)
    up = Rotation.from_euler("zy", shoulder, degrees=True).as_quat()
    axis = np.array([0.0, -1.0, 0.0]) if side == "left" else np.array([0.0, 1.0, 0.0])
    fo = Rotation.from_rotvec(axis * np.deg2rad(elbow)).as_quat()
    r[sk.names.index(f"{side}_upper_arm")] = np.roll(up, 1)
    r[sk.names.index(f"{side}_forearm")] = np.roll(fo, 1)
    return Posture(sk, r, app.rest.root_position)


def click_joint(v, app, name):
    j = app.rest.skeleton.names.index(name)
    p = app.joint_positions()[j]
    return v.click(p + np.array([0.0, 0.0, 3.0]), [0.0, 0.0, -1.0])


def readout_mm(app) -> float:
    m = re.search(r"error ([\d.]+) mm", app.info_md.content)
    assert m, app.info_md.content
    return float(m.group(1))


@pytest.mark.parametrize("method", METHODS)
def test_click_then_drag_reaches_the_target(viewer, method):
    app = viewer.app
    sk = app.rest.skeleton
    app.set_method(method)
    click = click_joint(viewer, app, "left_hand")
    assert click.joint == sk.names.index("left_hand")
    assert app.effector == click.joint
    want = bent(app, "left")
    target = display(app, fk(want)[0][click.joint])
    assert np.linalg.norm(target - app.target) > 0.1  # a real move
    app.gizmos["target"].on_change(target, app.target_wxyz, "update")  # what a drag calls
    viewer.tick(1 / 30)
    got = display(app, fk(app.posture)[0][click.joint])
    assert np.linalg.norm(got - target) < 1e-3, (method, np.linalg.norm(got - target))
    assert readout_mm(app) < 1.0
    assert method in app.info_md.content
    assert not viewer.errors
    # the effector's highlight is on the effector
    assert np.allclose(app.eff_h.points[0], got, atol=2e-3)  # viser keeps points in float16


def test_base_by_control_and_shift_click_and_reset(viewer):
    app = viewer.app
    sk = app.rest.skeleton
    app.set_effector(sk.names.index("right_hand"))
    app.click_sets = "Base"
    click_joint(viewer, app, "chest")
    assert app.base == sk.names.index("chest")
    assert np.allclose(app.base_h.points[0], app.joint_positions()[app.base], atol=2e-3)
    target = display(app, fk(bent(app, "right", (20.0, -30.0), 45.0))[0][app.effector])
    app.drag("target", target, app.target_wxyz)
    pos, _ = fk(app.posture)
    assert np.linalg.norm(display(app, pos[app.effector]) - target) < 1e-3
    above = sk.chain(sk.names.index("spine"))  # pelvis, spine: above the base, kept
    assert np.allclose(app.posture.rotations[list(above)], app.rest.rotations[list(above)])
    # shift-click a joint that is not above the effector: the base stays, the page says why
    thigh = app.joint_positions()[sk.names.index("left_thigh")]
    app.shift_click(thigh + np.array([0.0, 0.0, 3.0]), [0.0, 0.0, -1.0])
    assert app.base == sk.names.index("chest")
    assert "not above" in app.info_md.content
    # key R: the rest posture and the target back on the effector
    viewer.press("R")
    assert np.allclose(app.posture.rotations, app.rest.rotations)
    assert np.allclose(app.target, display(app, fk(app.rest)[0][app.effector]), atol=1e-9)
    assert not viewer.errors


def test_orientation_target(viewer):
    app = viewer.app
    sk = app.rest.skeleton
    j = sk.names.index("left_hand")
    app.set_effector(j)
    viewer.press("E")
    assert app.orient
    want = bent(app, "left", (-20.0, 35.0), 80.0)
    pos, world = fk(want)
    app.drag("target", display(app, pos[j]), np.roll(world[j].as_quat(), 1))
    gpos, gworld = fk(app.posture)
    assert np.linalg.norm(display(app, gpos[j]) - display(app, pos[j])) < 1e-3
    assert np.rad2deg((gworld[j] * world[j].inv()).magnitude()) < 0.5
    assert "orientation error" in app.info_md.content
    assert not viewer.errors


def test_analytic_on_a_joint_that_ends_no_limb_shows_why(viewer):
    app = viewer.app
    sk = app.rest.skeleton
    app.set_method("analytic")
    app.set_effector(sk.names.index("chest"))
    app.drag("target", app.target + np.array([0.05, 0.0, 0.0]), app.target_wxyz)
    assert "two-bone" in app.info_md.content
    assert not viewer.errors


def test_pinned_hands_and_feet_pose_a_keyframe(viewer):
    app = viewer.app
    sk = app.rest.skeleton
    app.set_mode(MODES[1])
    assert set(app.pins) == {"left foot", "left hand", "right foot", "right hand"}
    pins = {k: v.copy() for k, v in app.pins.items()}
    hand = sk.names.index("right_hand")
    target = display(app, fk(bent(app, "right", (25.0, 30.0), 70.0))[0][hand])
    app.gizmos["right hand"].on_change(target, np.array([1.0, 0, 0, 0]), "update")
    pos = display(app, fk(app.posture)[0])
    assert np.linalg.norm(pos[hand] - target) < 1e-3
    for part in ("left foot", "left hand", "right foot"):
        j = sk.names.index(limb_ends(sk.names)[part])
        assert np.linalg.norm(pos[j] - pins[part]) < 1e-3, part
    # the body down 5 cm: the knees bend, the feet stay on their pins
    body = app.player.view.body
    app.gizmos["body"].on_change(pos[body] - [0.0, 0.05, 0.0], np.array([1.0, 0, 0, 0]), "end")
    pos = display(app, fk(app.posture)[0])
    assert abs(pos[body][1] - (display(app, fk(app.rest)[0])[body][1] - 0.05)) < 1e-9
    for part in ("left foot", "right foot"):
        j = sk.names.index(limb_ends(sk.names)[part])
        assert np.linalg.norm(pos[j] - pins[part]) < 1e-3, part
    app.store_keyframe()
    assert len(app.keyframes) == 1 and "Keyframes stored: 1" in app.info_md.content
    assert not viewer.errors


def test_fabrik_points_mode(viewer):
    """The library's FABRIK joint points drawn alone: the effector's point on the target, each
    link as long as the bone between those joints in the rest pose, the base point kept."""
    app = viewer.app
    sk = app.rest.skeleton
    app.set_effector(sk.names.index("left_hand"))
    app.set_mode(MODES[2])
    assert not app.player.view.joints_h.visible and app.points_h.visible
    rest = display(app, fk(app.rest)[0])
    target = display(app, fk(bent(app, "left"))[0][app.effector])
    app.set_target("target", target)
    pts, links = app.chain_points, app.chain_links
    assert np.linalg.norm(pts[-1] - target) < 1e-3
    names = (
        app.solver(("left_hand",), False, "fabrik")
        .solve(app.rest, {"left_hand": app.to_file(target)})
        .point_names
    )
    assert len(links) == len(names) - 1  # a chain: every point but the first has a parent
    for a, b in links:
        ja, jb = sk.names.index(names[a]), sk.names.index(names[b])
        want = np.linalg.norm(rest[jb] - rest[ja])
        assert np.linalg.norm(pts[b] - pts[a]) == pytest.approx(want, abs=1e-6)
    assert np.allclose(pts[app._points_base], rest[0], atol=1e-6)  # the root, the base
    assert readout_mm(app) < 1.0 and "FABRIK points" in app.info_md.content
    assert np.allclose(app.links_h.points[:, 1], pts[links[:, 1]], atol=2e-3)
    assert not viewer.errors


def test_limb_ends_by_name():
    assert limb_ends(["Hips", "LeftHand", "LeftHandIndex1", "RightFoot", "RightToeBase"]) == {
        "left hand": "LeftHand",
        "right foot": "RightFoot",
    }
    assert limb_ends(["root", "lowerback", "lhand", "rhand", "lfoot", "rfoot"]) == {
        "left foot": "lfoot",
        "left hand": "lhand",
        "right foot": "rfoot",
        "right hand": "rhand",
    }
