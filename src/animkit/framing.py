"""Camera framing shared by the offscreen renderer and the viewer (pure numpy).

The rule: for a pinhole camera looking along a given ``direction`` with a given ``up``, put the
eye where every point to show projects inside a sub-rectangle of the image (the part the GUI
does not cover), with a margin, the points' projected bounding box centred in that rectangle and
touching its margin on the tighter axis, so the figure is as large as it can be while fully in
view. Nothing depends on units: scaling the points by ``k`` scales the eye and target by ``k``.

Image conventions: a viewport is ``(x0, y0, x1, y1)`` in fractions of the image width and height,
origin at the top-left corner (like pixels), so the left 70 % of the image is
``(0, 0, 0.7, 1)``. The camera's image x axis is ``direction x up`` (right), its image y axis is
``up`` made orthogonal to ``direction``.

:class:`Follower` tracks a moving character frame by frame with the same rule: the camera eases
towards each frame's ideal framing (no jitter from swinging limbs) and moves at once, by the
least amount, when easing would let a point leave the viewport. It is deterministic: the same
frames and time steps give the same cameras.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import AnimkitError

__all__ = [
    "Follower",
    "FramingError",
    "camera_basis",
    "direction_from_angles",
    "frame_points",
    "project",
]

FULL_VIEWPORT = (0.0, 0.0, 1.0, 1.0)


class FramingError(AnimkitError, ValueError):
    """Invalid framing parameters (field of view, aspect, direction, viewport, margin)."""


def direction_from_angles(azimuth: float, elevation: float) -> NDArray[np.float64]:
    """``(3,)`` unit view direction (from the eye towards the target) for a Y-up world: the eye
    sits at ``azimuth`` degrees about +Y (0: on the +Z side, 90: on the +X side) and
    ``elevation`` degrees above the horizon, looking back at the target."""
    az, el = np.deg2rad(float(azimuth)), np.deg2rad(float(elevation))
    return -np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])


def camera_basis(
    direction: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(right, image_up, forward)``: orthonormal ``(3,)`` axes of a camera looking along
    ``direction`` with ``up`` as the rough up direction.

    Raises:
        FramingError: a zero or non-finite direction, or ``up`` parallel to ``direction``.
    """
    d = np.asarray(direction, dtype=float).reshape(-1)
    u = np.asarray(up, dtype=float).reshape(-1)
    if d.shape != (3,) or u.shape != (3,):
        raise FramingError(f"direction and up must be 3-vectors, got {d.shape} and {u.shape}")
    nd, nu = np.linalg.norm(d), np.linalg.norm(u)
    if not (np.isfinite(nd) and nd > 1e-12 and np.isfinite(nu) and nu > 1e-12):
        raise FramingError(f"direction {d} and up {u} must be finite and non-zero")
    f = d / nd
    s = np.cross(f, u / nu)
    ns = np.linalg.norm(s)
    if ns < 1e-9:
        raise FramingError(f"up {u} is parallel to the view direction {d}")
    s /= ns
    return s, np.cross(s, f), f


def _check(fov_y: float, aspect: float, viewport, margin: float) -> tuple[float, float, NDArray]:
    fov_y, aspect, margin = float(fov_y), float(aspect), float(margin)
    if not (np.isfinite(fov_y) and 0.0 < fov_y < 179.0):
        raise FramingError(f"fov_y must be in (0, 179) degrees, got {fov_y}")
    if not (np.isfinite(aspect) and aspect > 0):
        raise FramingError(f"aspect must be a positive width/height ratio, got {aspect}")
    vp = np.asarray(FULL_VIEWPORT if viewport is None else viewport, dtype=float).reshape(-1)
    if vp.shape != (4,) or not np.all(np.isfinite(vp)):
        raise FramingError(f"viewport must be (x0, y0, x1, y1) fractions, got {viewport!r}")
    x0, y0, x1, y1 = vp
    if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
        raise FramingError(
            f"viewport must satisfy 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1, got {tuple(vp)}"
        )
    if not (np.isfinite(margin) and margin >= 0):
        raise FramingError(f"margin must be a non-negative fraction, got {margin}")
    ty = np.tan(np.deg2rad(fov_y) / 2)
    # the rectangle in normalised image coordinates (x right, y up, -1..1), shrunk by the margin:
    # margin is a fraction of the viewport's height, the same number of pixels on every side
    mx = margin * (y1 - y0) * 2 / aspect
    my = margin * (y1 - y0) * 2
    rect = np.array([2 * x0 - 1 + mx, 2 * x1 - 1 - mx, 1 - 2 * y1 + my, 1 - 2 * y0 - my])
    if rect[0] >= rect[1] or rect[2] >= rect[3]:
        raise FramingError(f"margin {margin} leaves nothing of the viewport {tuple(vp)}")
    return ty, aspect * ty, rect


def _points(points: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise FramingError(f"points must have shape (..., 3), got {p.shape}")
    p = p.reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        raise FramingError("no finite points to frame")
    return p


def _centre_axis(a: NDArray, depth: NDArray, t: float, lo: float, hi: float) -> float:
    """The eye coordinate ``e`` along one image axis that centres the projections
    ``q_i(e) = (a_i - e) / (depth_i * t)`` of the points in ``[lo, hi]``: ``max + min = lo +
    hi``. The sum is piecewise linear and strictly decreasing in ``e``: Newton steps on the
    current extreme pair (exact once the pair stops changing), kept inside a shrinking
    bracket and falling back to bisection."""
    c = 0.5 * (lo + hi)
    w = 1.0 / (depth * t)  # q_i = (a_i - e) * w_i
    g = a - c / w  # at e = g_i point i projects exactly on the centre
    left, right = float(g.min()), float(g.max())  # f(left) >= 0 >= f(right)
    if right - left <= 0:
        return left
    e = 0.5 * (left + right)
    for _ in range(100):
        q = (a - e) * w
        i, j = int(np.argmax(q)), int(np.argmin(q))
        f = float(q[i] + q[j] - 2 * c)
        if f == 0.0:
            return e
        if f > 0:
            left = e
        else:
            right = e
        # the root if the extreme pair stays the same
        step = (a[i] * w[i] + a[j] * w[j] - 2 * c) / (w[i] + w[j])
        if step == e or right - left <= 4 * np.finfo(float).eps * max(abs(left), abs(right)):
            return float(step) if left <= step <= right else e
        e = float(step) if left < step < right else 0.5 * (left + right)
    return e


def frame_points(
    points: ArrayLike,
    *,
    fov_y: float,
    aspect: float,
    direction: ArrayLike,
    up: ArrayLike = (0.0, 1.0, 0.0),
    viewport: Sequence[float] | None = None,
    margin: float = 0.06,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The eye and target of a camera that shows every point inside ``viewport``, centred.

    Args:
        points: ``(..., 3)`` world points to show (joints, end sites, mesh vertices of every
            shown character, over as many frames as should stay in view); non-finite rows are
            ignored. Any units.
        fov_y: the camera's vertical field of view, degrees.
        aspect: the whole image's width / height.
        direction: ``(3,)`` view direction, from the eye towards the target (any length).
        up: ``(3,)`` the world direction that should point up in the image.
        viewport: ``(x0, y0, x1, y1)`` the part of the image to frame the points in, fractions
            of the width and height from the top-left corner (default: the whole image). The
            viewer passes the part its GUI panel leaves uncovered.
        margin: empty border kept inside the viewport on every side, as a fraction of the
            viewport's height (the same number of pixels on all four sides).

    Returns:
        ``(eye, target)``, ``(3,)`` each: the camera position and a point on its optical axis at
        the depth of the points' middle, so ``look_at(eye, target, up)`` gives the camera. The
        points' projected bounding box is centred in the viewport and touches the margin on its
        tighter axis (on both sides of it).

    Raises:
        FramingError: no finite point, or invalid parameters.
    """
    ty, tx, rect = _check(fov_y, aspect, viewport, margin)
    return _frame(_points(points), ty, tx, rect, *camera_basis(direction, up))


def _frame(p: NDArray, ty: float, tx: float, rect: NDArray, s: NDArray, u: NDArray, f: NDArray):
    """:func:`frame_points` on checked input: finite ``p (N, 3)``, the tangents of the half
    fields of view, the normalised rectangle and the camera axes."""
    xl, xh, yl, yh = rect
    a, b, z = p @ s, p @ u, p @ f
    extent = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    if extent <= 1e-12 * (1.0 + float(np.abs(p).max())):
        extent = max(1.0, float(np.abs(p).max()))  # a single point: show a unit's worth around it
        z_lo = float(z.min())
        ez = z_lo - extent / (2 * ty)
    else:
        # point i is inside [xl, xh] horizontally iff  xl*tx*(z_i-ez) <= a_i-ea <= xh*tx*(z_i-ez);
        # the farthest-forward eye that satisfies this for all i touches both sides:
        ez_x = (float((a - xh * tx * z).max()) - float((a - xl * tx * z).min())) / ((xl - xh) * tx)
        ez_y = (float((b - yh * ty * z).max()) - float((b - yl * ty * z).min())) / ((yl - yh) * ty)
        ez = min(ez_x, ez_y)
        # never closer than a small fraction of the extent to the nearest point
        ez = min(ez, float(z.min()) - 0.02 * extent)
    depth = z - ez
    ea = _centre_axis(a, depth, tx, xl, xh)
    eb = _centre_axis(b, depth, ty, yl, yh)
    eye = ea * s + eb * u + ez * f
    mid = 0.5 * (float(z.min()) + float(z.max())) - ez
    return eye, eye + mid * f


def project(
    points: ArrayLike,
    eye: ArrayLike,
    target: ArrayLike,
    *,
    fov_y: float,
    aspect: float,
    up: ArrayLike = (0.0, 1.0, 0.0),
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pinhole projection of ``points (..., 3)`` for a look-at camera.

    Returns:
        ``(uv, depth)``: ``uv (..., 2)`` in fractions of the image width and height from the
        top-left corner (the viewport convention; inside the image when in [0, 1]) and
        ``depth (...)`` along the view direction (positive in front of the eye).
    """
    ty, tx, _ = _check(fov_y, aspect, None, 0.0)
    eye = np.asarray(eye, dtype=float)
    s, u, f = camera_basis(np.asarray(target, dtype=float) - eye, up)
    q = np.asarray(points, dtype=float) - eye
    depth = q @ f
    with np.errstate(divide="ignore", invalid="ignore"):
        x = (q @ s) / (depth * tx)
        y = (q @ u) / (depth * ty)
    return np.stack([(x + 1) / 2, (1 - y) / 2], axis=-1), depth


class Follower:
    """Frame-by-frame camera that follows moving points with the :func:`frame_points` rule.

    Each :meth:`update` computes the ideal framing of the frame's points and moves the current
    eye towards it with exponential easing: across the image with time constant ``smoothing``
    seconds and in depth (the figure's size) with ``zoom_smoothing`` seconds, so swinging limbs
    do not shake or pump the view. If the eased camera would let a point come nearer the
    viewport's edge than ``slack`` times the margin (the rest of the margin is the room easing
    may use), the eye moves on towards the ideal by the least amount that keeps every point
    inside that. The first update returns the ideal framing. Deterministic: no clocks,
    no randomness; the state is the current eye only.

    Args:
        fov_y, aspect, direction, up, viewport, margin: as for :func:`frame_points`;
            :meth:`update` can change ``direction``, ``aspect`` and ``viewport`` per frame
            (an orbiting user, a resized window).
        smoothing: time constant (s) of the sideways and vertical easing; 0 snaps.
        zoom_smoothing: time constant (s) of the easing in depth; 0 snaps.
        slack: the share of the margin always kept clear, in [0, 1] (0: points may touch the
            viewport's edge; 1: they always stay inside the margin).
    """

    def __init__(
        self,
        *,
        fov_y: float,
        aspect: float,
        direction: ArrayLike,
        up: ArrayLike = (0.0, 1.0, 0.0),
        viewport: Sequence[float] | None = None,
        margin: float = 0.06,
        smoothing: float = 0.3,
        zoom_smoothing: float = 1.0,
        slack: float = 0.5,
    ) -> None:
        _check(fov_y, aspect, viewport, margin)
        camera_basis(direction, up)
        if not (np.isfinite(smoothing) and smoothing >= 0):
            raise FramingError(f"smoothing must be >= 0 seconds, got {smoothing}")
        if not (np.isfinite(zoom_smoothing) and zoom_smoothing >= 0):
            raise FramingError(f"zoom_smoothing must be >= 0 seconds, got {zoom_smoothing}")
        self.fov_y, self.aspect, self.margin = float(fov_y), float(aspect), float(margin)
        self.direction = np.asarray(direction, dtype=float).copy()
        self.up = np.asarray(up, dtype=float).copy()
        self.viewport = FULL_VIEWPORT if viewport is None else tuple(float(v) for v in viewport)
        if not (np.isfinite(slack) and 0.0 <= slack <= 1.0):
            raise FramingError(f"slack must be in [0, 1], got {slack}")
        self.smoothing, self.zoom_smoothing = float(smoothing), float(zoom_smoothing)
        self.slack = float(slack)
        self.eye: NDArray[np.float64] | None = None

    def reset(self) -> None:
        """Forget the current camera: the next update frames its points exactly."""
        self.eye = None

    def _inside(self, p: NDArray, eye: NDArray, s, u, f) -> bool:
        ty, tx, (xl, xh, yl, yh) = _check(
            self.fov_y, self.aspect, self.viewport, self.slack * self.margin
        )
        q = p - eye
        depth = q @ f
        if np.any(depth <= 0):
            return False
        x = (q @ s) / (depth * tx)
        y = (q @ u) / (depth * ty)
        return bool(x.min() >= xl and x.max() <= xh and y.min() >= yl and y.max() <= yh)

    def update(
        self,
        points: ArrayLike,
        dt: float,
        *,
        direction: ArrayLike | None = None,
        aspect: float | None = None,
        viewport: Sequence[float] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` seconds to a frame showing ``points (..., 3)``.

        Returns:
            ``(eye, target)`` as for :func:`frame_points`.
        """
        if direction is not None:
            camera_basis(direction, self.up)
            self.direction = np.asarray(direction, dtype=float).copy()
        if aspect is not None:
            _check(self.fov_y, aspect, self.viewport, self.margin)
            self.aspect = float(aspect)
        if viewport is not None:
            _check(self.fov_y, self.aspect, viewport, self.margin)
            self.viewport = tuple(float(v) for v in viewport)
        dt = float(dt)
        if not (np.isfinite(dt) and dt >= 0):
            raise FramingError(f"dt must be >= 0 seconds, got {dt}")
        p = _points(points)
        s, u, f = camera_basis(self.direction, self.up)
        ty, tx, rect = _check(self.fov_y, self.aspect, self.viewport, self.margin)
        ideal_eye, ideal_target = _frame(p, ty, tx, rect, s, u, f)
        if self.eye is None:
            self.eye = ideal_eye
            return ideal_eye.copy(), ideal_target
        basis = np.stack([s, u, f])
        old, new = basis @ self.eye, basis @ ideal_eye

        def ease(tau: float) -> float:
            return 1.0 if tau <= 0 else float(1.0 - np.exp(-dt / tau))

        k = np.array([ease(self.smoothing), ease(self.smoothing), ease(self.zoom_smoothing)])
        eye = (old + k * (new - old)) @ basis
        if not self._inside(p, eye, s, u, f):
            lo, hi = 0.0, 1.0  # lo: outside, hi: inside (the ideal framing is)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if self._inside(p, eye + mid * (ideal_eye - eye), s, u, f):
                    hi = mid
                else:
                    lo = mid
            eye = eye + hi * (ideal_eye - eye)
        self.eye = eye
        depth = p @ f - float(eye @ f)
        mid_depth = 0.5 * (float(depth.min()) + float(depth.max()))
        return eye.copy(), eye + mid_depth * f
