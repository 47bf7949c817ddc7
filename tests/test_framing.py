"""The shared camera framing rule, checked with a pinhole camera written here (gluLookAt +
gluPerspective in homogeneous coordinates, not the module's own projection)."""

from __future__ import annotations

import numpy as np
import pytest

from animkit.framing import (
    Follower,
    FramingError,
    direction_from_angles,
    frame_points,
)


def pinhole_pixels(points, eye, target, up, fov_y_deg, width, height):
    """OpenGL-style projection to pixel coordinates (x right, y down from the top-left) and
    clip-space w (> 0 in front of the camera)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up / np.linalg.norm(up))
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    cot = 1.0 / np.tan(np.radians(fov_y_deg) / 2)
    near, far = 1e-3, 1e6
    proj = np.array(
        [
            [cot * height / width, 0, 0, 0],
            [0, cot, 0, 0],
            [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
            [0, 0, -1, 0],
        ]
    )
    hom = np.c_[np.asarray(points, float).reshape(-1, 3), np.ones(len(points))]
    clip = hom @ (proj @ view).T
    ndc = clip[:, :2] / clip[:, 3:4]
    px = (ndc[:, 0] + 1) / 2 * width
    py = (1 - ndc[:, 1]) / 2 * height
    return np.c_[px, py], clip[:, 3]


def figure(rng, scale=1.0, centre=(0.0, 0.0, 0.0), up=1):
    """A standing-figure-like cloud: 1.8 tall (along axis ``up``), 0.5 wide, 0.3 deep."""
    p = rng.uniform(-0.5, 0.5, size=(300, 3)) * np.array([0.5, 0.3, 0.3])
    p[:, 1] = rng.uniform(0, 1.8, size=300)
    if up == 2:  # Z-up
        p = p[:, [0, 2, 1]]
    return (p + np.asarray(centre)) * scale


CASES = [
    # (width, height, viewport, fov)
    (1400, 900, (0.0, 0.0, 0.72, 1.0), 50.0),
    (1280, 720, (0.0, 0.0, 0.7, 1.0), 60.0),
    (640, 480, None, 40.0),
    (480, 800, None, 40.0),
    (800, 600, (0.25, 0.1, 0.75, 0.6), 30.0),
]


@pytest.mark.parametrize("width,height,viewport,fov", CASES)
@pytest.mark.parametrize("scale", [1.0, 100.0, 0.0254])
@pytest.mark.parametrize("azimuth,elevation", [(30.0, 15.0), (-120.0, 40.0), (90.0, -10.0)])
def test_points_fill_the_viewport_centred(width, height, viewport, fov, scale, azimuth, elevation):
    rng = np.random.default_rng(7)
    pts = figure(rng, scale, centre=(3.0, 0.0, -5.0))
    d = direction_from_angles(azimuth, elevation)
    margin = 0.06
    eye, target = frame_points(
        pts, fov_y=fov, aspect=width / height, direction=d, viewport=viewport, margin=margin
    )
    px, w = pinhole_pixels(pts, eye, target, (0, 1, 0), fov, width, height)
    assert np.all(w > 0)
    x0, y0, x1, y1 = (0, 0, 1, 1) if viewport is None else viewport
    rx0, rx1, ry0, ry1 = x0 * width, x1 * width, y0 * height, y1 * height
    m = margin * (ry1 - ry0)  # pixels on every side
    tol = 1e-6 * width
    lo, hi = px.min(axis=0), px.max(axis=0)
    assert lo[0] >= rx0 + m - tol and hi[0] <= rx1 - m + tol
    assert lo[1] >= ry0 + m - tol and hi[1] <= ry1 - m + tol
    # centred in the viewport
    assert abs((lo[0] + hi[0]) / 2 - (rx0 + rx1) / 2) < 1e-6 * width
    assert abs((lo[1] + hi[1]) / 2 - (ry0 + ry1) / 2) < 1e-6 * height
    # as large as possible: it touches the margin on one axis
    slack_x = (rx1 - rx0 - 2 * m) - (hi[0] - lo[0])
    slack_y = (ry1 - ry0 - 2 * m) - (hi[1] - lo[1])
    assert min(slack_x, slack_y) < 1e-6 * width
    # the view direction is the one asked for
    look = (target - eye) / np.linalg.norm(target - eye)
    assert np.allclose(look, d / np.linalg.norm(d), atol=1e-12)


def test_scale_invariance_and_standing_figure_height():
    rng = np.random.default_rng(3)
    pts = figure(rng)
    kw = dict(fov_y=45.0, aspect=4 / 3, direction=direction_from_angles(30, 15))
    e1, t1 = frame_points(pts, **kw)
    e2, t2 = frame_points(pts * 100.0, **kw)
    assert np.allclose(e2, 100 * e1, rtol=1e-9) and np.allclose(t2, 100 * t1, rtol=1e-9)
    px, _ = pinhole_pixels(pts, e1, t1, (0, 1, 0), 45.0, 640, 480)
    assert np.ptp(px[:, 1]) > 0.8 * 480  # a standing figure spans most of the height


def test_z_up_world():
    rng = np.random.default_rng(5)
    pts = figure(rng, 10.0, up=2)
    d = np.array([-1.0, -2.0, -0.5])
    eye, target = frame_points(pts, fov_y=40, aspect=1.5, direction=d, up=(0, 0, 1))
    px, w = pinhole_pixels(pts, eye, target, (0, 0, 1), 40, 600, 400)
    assert np.all(w > 0)
    assert np.all((px >= -1e-6) & (px <= np.array([600, 400]) + 1e-6))
    # up is up: the top of the figure (largest z) is higher in the image than its feet
    assert px[np.argmax(pts[:, 2]), 1] < px[np.argmin(pts[:, 2]), 1]


def test_single_point_and_bad_input():
    eye, target = frame_points([[1.0, 2.0, 3.0]], fov_y=40, aspect=1, direction=(0, 0, -1))
    assert np.all(np.isfinite(eye)) and np.allclose(target[:2], [1, 2])
    with pytest.raises(FramingError, match="no finite points"):
        frame_points(np.full((4, 3), np.nan), fov_y=40, aspect=1, direction=(0, 0, -1))
    with pytest.raises(FramingError, match="parallel"):
        frame_points([[0, 0, 0], [1, 1, 1]], fov_y=40, aspect=1, direction=(0, 2, 0))
    with pytest.raises(FramingError, match="viewport"):
        frame_points(
            [[0, 0, 0], [1, 1, 1]],
            fov_y=40,
            aspect=1,
            direction=(0, 0, 1),
            viewport=(0.5, 0, 0.2, 1),
        )
    with pytest.raises(FramingError, match="fov_y"):
        frame_points([[0, 0, 0], [1, 1, 1]], fov_y=0, aspect=1, direction=(0, 0, 1))
    with pytest.raises(FramingError, match="margin"):
        frame_points([[0, 0, 0], [1, 1, 1]], fov_y=40, aspect=1, direction=(0, 0, 1), margin=0.6)


def walker(n, fps, speed, rng_seed=11):
    """A figure walking along +X at ``speed`` per second, arms swinging 0.5 sideways/forward."""
    rng = np.random.default_rng(rng_seed)
    body = figure(rng)
    frames = []
    for k in range(n):
        t = k / fps
        p = body.copy()
        p[:, 0] += speed * t
        arm = np.array(
            [[speed * t + 0.45 * np.sin(2 * np.pi * t), 1.2, 0.4 * np.cos(2 * np.pi * t)]]
        )
        frames.append(np.concatenate([p, arm]))
    return frames


@pytest.mark.parametrize("width,height,viewport", [(1400, 900, (0, 0, 0.72, 1)), (640, 480, None)])
def test_follower_keeps_walker_in_view_without_jitter(width, height, viewport):
    fps, fov = 30.0, 45.0
    frames = walker(300, fps, speed=1.4)
    d = direction_from_angles(30, 15)
    kw = dict(fov_y=fov, aspect=width / height, direction=d, viewport=viewport, margin=0.06)
    fol = Follower(**kw)
    x0, y0, x1, y1 = (0, 0, 1, 1) if viewport is None else viewport
    eyes, ideal = [], []
    for p in frames:
        eye, target = fol.update(p, 1 / fps)
        px, w = pinhole_pixels(p, eye, target, (0, 1, 0), fov, width, height)
        assert np.all(w > 0)
        tol = 1e-6 * width
        m = 0.5 * 0.06 * (y1 - y0) * height  # half the margin stays clear (slack=0.5)
        assert px[:, 0].min() >= x0 * width + m - tol and px[:, 0].max() <= x1 * width - m + tol
        assert px[:, 1].min() >= y0 * height + m - tol and px[:, 1].max() <= y1 * height - m + tol
        assert np.ptp(px[:, 1]) > 0.25 * height
        eyes.append(eye)
        ideal.append(frame_points(p, **kw)[0])
    eyes, ideal = np.array(eyes), np.array(ideal)
    # jitter: second differences of the followed eye are much smaller than the ideal's
    acc = np.linalg.norm(np.diff(eyes[30:], 2, axis=0), axis=1)
    acc_ideal = np.linalg.norm(np.diff(ideal[30:], 2, axis=0), axis=1)
    assert acc.max() < 0.25 * acc_ideal.max()
    # the first frame is framed exactly; the camera keeps up with the walker
    assert np.allclose(eyes[0], ideal[0])
    assert eyes[-1][0] - eyes[0][0] > 0.9 * 1.4 * 299 / fps
    # deterministic
    fol2 = Follower(**kw)
    again = np.array([fol2.update(p, 1 / fps)[0] for p in frames])
    assert np.array_equal(again, eyes)


def test_follower_snaps_when_a_point_would_leave():
    kw = dict(fov_y=40.0, aspect=1.0, direction=(0, 0, -1), smoothing=10.0, zoom_smoothing=10.0)
    fol = Follower(**kw)
    rng = np.random.default_rng(2)
    body = figure(rng)
    fol.update(body, 1 / 30)
    jumped = body + np.array([5.0, 0, 0])  # a teleport: easing alone would lose it
    eye, target = fol.update(jumped, 1 / 30)
    px, w = pinhole_pixels(jumped, eye, target, (0, 1, 0), 40.0, 100, 100)
    assert np.all(w > 0) and px.min() >= -1e-6 and px.max() <= 100 + 1e-6
