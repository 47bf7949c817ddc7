"""Rotations as pure array functions.

Conventions (used everywhere in animkit):

* **Quaternions** are arrays of shape ``(..., 4)`` in **scalar-first order ``(w, x, y, z)``**,
  Hamilton product, representing *active* rotations of column vectors: ``v' = q v q*``.
  Functions accept non-unit quaternions and normalise where the result depends on it.
* **Rotation matrices** are ``(..., 3, 3)`` and act on column vectors: ``v' = R @ v``.
* **Euler angles** are ``(..., 3)`` arrays listed in the order of the ``order`` string
  (``"ZXY"`` means ``angles[..., 0]`` is about Z, ``[..., 1]`` about X, ``[..., 2]`` about Y).
  ``convention="intrinsic"`` (the default, and what BVH channel orders mean): rotate about Z,
  then about the *new* X, then the newer Y, i.e. ``R = Rz(a0) @ Rx(a1) @ Ry(a2)``.
  ``convention="extrinsic"``: rotate about the fixed Z, then the fixed X, then the fixed Y,
  i.e. ``R = Ry(a2) @ Rx(a1) @ Rz(a0)``. All 12 orders (6 Tait-Bryan such as ``"XYZ"``, 6 proper
  Euler such as ``"ZXZ"``) are supported; angles are radians unless ``degrees=True``.
* **Axis-angle**: a unit axis ``(..., 3)`` and an angle ``(...)`` in radians.
* **Rotation vector / exponential map** (``rotvec``): ``axis * angle``, shape ``(..., 3)``.
  The **quaternion log** (:func:`quat_log`) is half of it: ``log(q) = axis * angle / 2``, and
  :func:`quat_exp` is its inverse.

Every function broadcasts over leading dimensions and is vectorised with numpy (no Python loop
per element). Inputs are never modified.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import RotationError

__all__ = [
    "EULER_ORDERS",
    "check_order",
    "euler_equivalent",
    "euler_to_matrix",
    "euler_to_quat",
    "matrix_orthonormalize",
    "matrix_to_euler",
    "matrix_to_quat",
    "quat_angle",
    "quat_apply",
    "quat_average",
    "quat_between",
    "quat_canonical",
    "quat_conjugate",
    "quat_exp",
    "quat_from_axis_angle",
    "quat_from_rotvec",
    "quat_identity",
    "quat_inverse",
    "quat_log",
    "quat_mul",
    "quat_normalize",
    "quat_slerp",
    "quat_to_axis_angle",
    "quat_to_euler",
    "quat_to_matrix",
    "quat_to_rotvec",
    "quat_unroll",
]

Convention = Literal["intrinsic", "extrinsic"]

_AXES = "XYZ"
#: The 12 Euler axis orders: six Tait-Bryan and six proper Euler sequences.
EULER_ORDERS: tuple[str, ...] = (
    "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX",
    "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ",
)  # fmt: skip

_GIMBAL_EPS = 1e-7


def _float(x: ArrayLike) -> NDArray[np.floating]:
    a = np.asarray(x)
    if a.dtype.kind != "f":
        a = a.astype(np.float64)
    return a


def _check_last(a: NDArray, n: int, what: str) -> None:
    if a.ndim == 0 or a.shape[-1] != n:
        raise RotationError(f"{what} must have a last axis of size {n}, got shape {a.shape}")


def check_order(order: str) -> tuple[int, int, int]:
    """Validate an Euler order string (case-insensitive) and return its axis indices."""
    if not isinstance(order, str) or order.upper() not in EULER_ORDERS:
        raise RotationError(f"unknown Euler order {order!r}; expected one of {EULER_ORDERS}")
    o = order.upper()
    return _AXES.index(o[0]), _AXES.index(o[1]), _AXES.index(o[2])


def _check_convention(convention: str) -> bool:
    """Return True for intrinsic."""
    if convention not in ("intrinsic", "extrinsic"):
        raise RotationError(f"convention must be 'intrinsic' or 'extrinsic', got {convention!r}")
    return convention == "intrinsic"


# --------------------------------------------------------------------------------------------
# Quaternion algebra
# --------------------------------------------------------------------------------------------


def quat_identity(shape: int | tuple[int, ...] = (), dtype=np.float64) -> NDArray[np.floating]:
    """Identity quaternions of shape ``shape + (4,)``."""
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    q = np.zeros((*shape, 4), dtype=dtype)
    q[..., 0] = 1.0
    return q


def quat_normalize(q: ArrayLike) -> NDArray[np.floating]:
    """Unit quaternions ``(..., 4)``.

    Raises:
        RotationError: if any quaternion has zero or non-finite norm.
    """
    q = _float(q)
    _check_last(q, 4, "quaternion")
    n = np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    if not np.all(np.isfinite(n)) or np.any(n == 0):
        raise RotationError("cannot normalise a quaternion of zero or non-finite norm")
    return q / n


def quat_mul(a: ArrayLike, b: ArrayLike) -> NDArray[np.floating]:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``), broadcasting ``(..., 4)``."""
    a = _float(a)
    b = _float(b)
    _check_last(a, 4, "quaternion")
    _check_last(b, 4, "quaternion")
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def quat_conjugate(q: ArrayLike) -> NDArray[np.floating]:
    """Conjugate ``(w, -x, -y, -z)``."""
    q = _float(q)
    _check_last(q, 4, "quaternion")
    return q * np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_inverse(q: ArrayLike) -> NDArray[np.floating]:
    """Multiplicative inverse ``q* / |q|^2`` (equals the conjugate for unit quaternions)."""
    q = _float(q)
    _check_last(q, 4, "quaternion")
    n2 = np.sum(q * q, axis=-1, keepdims=True)
    if np.any(n2 == 0) or not np.all(np.isfinite(n2)):
        raise RotationError("cannot invert a quaternion of zero or non-finite norm")
    return quat_conjugate(q) / n2


def quat_apply(q: ArrayLike, v: ArrayLike) -> NDArray[np.floating]:
    """Rotate vectors ``v (..., 3)`` by quaternions ``q (..., 4)`` (normalised here)."""
    q = quat_normalize(q)
    v = _float(v)
    _check_last(v, 3, "vector")
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_canonical(q: ArrayLike) -> NDArray[np.floating]:
    """The representative with ``w >= 0`` of each ``±q`` pair (both are the same rotation)."""
    q = _float(q)
    _check_last(q, 4, "quaternion")
    return np.where(q[..., :1] < 0, -q, q)


def quat_unroll(q: ArrayLike, axis: int = 0) -> NDArray[np.floating]:
    """Flip signs along ``axis`` (usually time) so neighbouring quaternions are in the same
    hemisphere (non-negative dot product). Removes the ``q``/``-q`` jumps that break linear
    blending and finite differences. ``q`` is ``(..., 4)``; ``axis`` indexes a leading axis."""
    q = _float(q)
    _check_last(q, 4, "quaternion")
    axis = axis % (q.ndim - 1) if q.ndim > 1 else 0
    if q.ndim < 2 or q.shape[axis] < 2:
        return q.copy()
    qm = np.moveaxis(q, axis, 0)
    dots = np.sum(qm[1:] * qm[:-1], axis=-1)
    sign = np.where(dots < 0, -1.0, 1.0)
    flips = np.concatenate([np.ones_like(sign[:1]), np.cumprod(sign, axis=0)], axis=0)
    return np.moveaxis(qm * flips[..., None], 0, axis)


def quat_angle(a: ArrayLike, b: ArrayLike | None = None) -> NDArray[np.floating]:
    """Rotation angle in radians ``[0, pi]`` of ``a`` (or of ``a^-1 b`` when ``b`` is given)."""
    a = quat_normalize(a)
    if b is None:
        w = np.abs(a[..., 0])
        v = np.linalg.norm(a[..., 1:], axis=-1)
    else:
        b = quat_normalize(b)
        d = quat_mul(quat_conjugate(a), b)
        w = np.abs(d[..., 0])
        v = np.linalg.norm(d[..., 1:], axis=-1)
    return 2.0 * np.arctan2(v, w)


def quat_slerp(
    a: ArrayLike, b: ArrayLike, t: ArrayLike, shortest: bool = True
) -> NDArray[np.floating]:
    """Spherical linear interpolation from ``a`` (t=0) to ``b`` (t=1).

    Args:
        a, b: quaternions ``(..., 4)`` (normalised here).
        t: interpolation parameter, broadcast against ``a.shape[:-1]``; values outside [0, 1]
            extrapolate along the same great circle.
        shortest: take the shorter arc (flip ``b`` when ``a . b < 0``), which is what is wanted
            for rotations; ``False`` interpolates the quaternions literally.
    """
    a = quat_normalize(a)
    b = quat_normalize(b)
    t = _float(t)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    if shortest:
        b = np.where(d < 0, -b, b)
        d = np.abs(d)
    d = np.clip(d, -1.0, 1.0)
    theta = np.arccos(d)
    s = np.sin(theta)
    small = s < 1e-6
    safe_s = np.where(small, 1.0, s)
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe_s)
    wb = np.where(small, t, np.sin(t * theta) / safe_s)
    out = wa * a + wb * b
    opposite = small & (d < 0)  # only without ``shortest``: b is (nearly) -a
    if np.any(opposite):
        # the great circle through a and -a is not unique: go through the quaternion that is
        # orthogonal to a in the direction of b's deviation from -a, or a fixed orthogonal one
        perp = b - d * a
        n = np.linalg.norm(perp, axis=-1, keepdims=True)
        w, x, y, z = np.moveaxis(a, -1, 0)
        fixed = np.stack([-x, w, -z, y], axis=-1)
        perp = np.where(n > 1e-9, perp / np.where(n > 1e-9, n, 1.0), fixed)
        ang = t * theta
        out = np.where(opposite, np.cos(ang) * a + np.sin(ang) * perp, out)
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def quat_between(u: ArrayLike, v: ArrayLike) -> NDArray[np.floating]:
    """Shortest-arc rotation taking direction ``u`` to direction ``v`` (both ``(..., 3)``, any
    non-zero length). For opposite directions a half-turn about an axis perpendicular to ``u``
    is returned."""
    u = _float(u)
    v = _float(v)
    _check_last(u, 3, "vector")
    _check_last(v, 3, "vector")
    nu = np.linalg.norm(u, axis=-1, keepdims=True)
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(nu == 0) or np.any(nv == 0):
        raise RotationError("quat_between needs non-zero vectors")
    u = u / nu
    v = v / nv
    u, v = np.broadcast_arrays(u, v)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    xyz = np.cross(u, v)
    # Opposite vectors: pick any axis perpendicular to u.
    opposite = w[..., 0] < 1e-12
    if np.any(opposite):
        alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(alt, axis=-1) < 1e-6
        alt = np.where(weak[..., None], np.cross(u, np.array([0.0, 1.0, 0.0])), alt)
        alt = alt / np.linalg.norm(alt, axis=-1, keepdims=True)
        xyz = np.where(opposite[..., None], alt, xyz)
        w = np.where(opposite[..., None], 0.0, w)
    q = np.concatenate([w, xyz], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_average(
    q: ArrayLike, weights: ArrayLike | None = None, axis: int = -2
) -> NDArray[np.floating]:
    """Weighted average rotation (Markley et al. 2007): the unit quaternion maximising
    ``sum_i w_i (q_i . q)^2``, i.e. the principal eigenvector of ``sum_i w_i q_i q_i^T``.

    Sign-invariant (``q`` and ``-q`` count the same), unlike a normalised weighted sum.

    Args:
        q: quaternions with the averaged set along ``axis`` (default: the axis before the
            components), e.g. ``(..., N, 4)``.
        weights: ``(..., N)`` non-negative weights broadcast against ``q.shape[:-1]``.
    Returns:
        ``(..., 4)`` canonical (``w >= 0``) unit quaternions.
    """
    q = quat_normalize(q)
    if q.ndim < 2:
        raise RotationError("quat_average needs a set of quaternions, shape (..., N, 4)")
    if not -q.ndim <= axis < q.ndim or axis % q.ndim == q.ndim - 1:
        raise RotationError(
            f"quat_average: axis {axis} is not a set axis of quaternions of shape {q.shape}"
        )
    axis = axis % q.ndim
    if weights is None:
        w = np.ones(q.shape[:-1])
    else:
        # weights are laid out like q without its component axis (the caller's layout)
        try:
            w = np.broadcast_to(_float(weights), q.shape[:-1])
        except ValueError:
            raise RotationError(
                f"quat_average weights of shape {np.shape(weights)} do not match the "
                f"quaternions' shape {q.shape[:-1]}"
            ) from None
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise RotationError("quat_average weights must be finite and non-negative")
    q = np.moveaxis(q, axis, -2)
    w = np.moveaxis(w, axis, -1)
    if np.any(np.sum(w, axis=-1) <= 0):
        raise RotationError("quat_average weights must not all be zero")
    m = np.einsum("...n,...ni,...nj->...ij", w, q, q)
    _, vecs = np.linalg.eigh(m)
    return quat_canonical(vecs[..., :, -1])


# --------------------------------------------------------------------------------------------
# Matrices
# --------------------------------------------------------------------------------------------


def quat_to_matrix(q: ArrayLike) -> NDArray[np.floating]:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` (any non-zero norm)."""
    q = _float(q)
    _check_last(q, 4, "quaternion")
    w, x, y, z = np.moveaxis(q, -1, 0)
    n2 = w * w + x * x + y * y + z * z
    if np.any(n2 == 0):
        raise RotationError("zero quaternion has no rotation matrix")
    s = 2.0 / n2
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    m = np.empty((*q.shape[:-1], 3, 3), dtype=q.dtype)
    m[..., 0, 0] = 1.0 - (yy + zz)
    m[..., 0, 1] = xy - wz
    m[..., 0, 2] = xz + wy
    m[..., 1, 0] = xy + wz
    m[..., 1, 1] = 1.0 - (xx + zz)
    m[..., 1, 2] = yz - wx
    m[..., 2, 0] = xz - wy
    m[..., 2, 1] = yz + wx
    m[..., 2, 2] = 1.0 - (xx + yy)
    return m


def matrix_to_quat(m: ArrayLike) -> NDArray[np.floating]:
    """Unit quaternions ``(..., 4)`` (``w >= 0``) from rotation matrices ``(..., 3, 3)``.

    Uses the numerically stable branch (largest of trace and diagonal, Shepperd's method) for
    each matrix. Slightly non-orthonormal input gives the quaternion of a nearby rotation; use
    :func:`matrix_orthonormalize` first for badly conditioned matrices.
    """
    m = _float(m)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise RotationError(f"rotation matrices must have shape (..., 3, 3), got {m.shape}")
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack([1.0 + tr, m21 - m12, m02 - m20, m10 - m01], -1),
            np.stack([m21 - m12, 1.0 + m00 - m11 - m22, m01 + m10, m02 + m20], -1),
            np.stack([m02 - m20, m01 + m10, 1.0 - m00 + m11 - m22, m12 + m21], -1),
            np.stack([m10 - m01, m02 + m20, m12 + m21, 1.0 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )
    choice = np.argmax(np.stack([tr, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cand, choice[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_canonical(q)


def matrix_orthonormalize(m: ArrayLike) -> NDArray[np.floating]:
    """Nearest rotation matrix (in the Frobenius sense, via SVD) to each ``(..., 3, 3)``."""
    m = _float(m)
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


# --------------------------------------------------------------------------------------------
# Axis-angle, rotation vector, log/exp
# --------------------------------------------------------------------------------------------


def quat_from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.floating]:
    """Quaternions from unit (or any non-zero) ``axis (..., 3)`` and ``angle (...)`` radians.

    A zero axis is accepted only with a zero angle (giving the identity)."""
    axis = _float(axis)
    _check_last(axis, 3, "axis")
    angle = _float(angle)
    n = np.linalg.norm(axis, axis=-1)
    zero = n == 0
    if np.any(zero & (np.broadcast_to(angle, np.broadcast_shapes(n.shape, angle.shape)) != 0)):
        raise RotationError("rotation axis of zero length with a non-zero angle")
    unit = axis / np.where(zero, 1.0, n)[..., None]
    h = 0.5 * angle
    return np.concatenate([np.cos(h)[..., None], np.sin(h)[..., None] * unit], axis=-1)


def quat_to_axis_angle(q: ArrayLike) -> tuple[NDArray[np.floating], NDArray[np.floating]]:
    """``(axis (..., 3), angle (...))`` with angle in ``[0, pi]``; the axis is ``(1, 0, 0)``
    for the identity."""
    q = quat_canonical(quat_normalize(q))
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    small = s < 1e-300
    axis = np.where(
        small[..., None], np.array([1.0, 0.0, 0.0]), v / np.where(small, 1.0, s)[..., None]
    )
    return axis, angle


def quat_from_rotvec(r: ArrayLike) -> NDArray[np.floating]:
    """Exponential map: quaternions from rotation vectors ``axis * angle`` ``(..., 3)``."""
    r = _float(r)
    _check_last(r, 3, "rotation vector")
    theta = np.linalg.norm(r, axis=-1)
    h = 0.5 * theta
    small = theta < 1e-4
    # sin(theta/2)/theta, with its Taylor series near zero.
    k = np.where(
        small, 0.5 - theta**2 / 48.0 + theta**4 / 3840.0, np.sin(h) / np.where(small, 1.0, theta)
    )
    return np.concatenate([np.cos(h)[..., None], k[..., None] * r], axis=-1)


def quat_to_rotvec(q: ArrayLike) -> NDArray[np.floating]:
    """Logarithm map: rotation vectors ``axis * angle`` ``(..., 3)``, angle in ``[0, pi]``."""
    q = quat_canonical(quat_normalize(q))
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    small = s < 1e-8
    # angle / sin(angle/2) = 2 + angle^2/12 + ... near zero
    k = np.where(small, 2.0 + angle**2 / 12.0, angle / np.where(small, 1.0, s))
    return k[..., None] * v


def quat_log(q: ArrayLike) -> NDArray[np.floating]:
    """Quaternion logarithm of unit quaternions: ``axis * angle / 2`` ``(..., 3)``."""
    return 0.5 * quat_to_rotvec(q)


def quat_exp(v: ArrayLike) -> NDArray[np.floating]:
    """Inverse of :func:`quat_log`: ``exp((0, v)) = (cos|v|, sin|v| v/|v|)``."""
    return quat_from_rotvec(2.0 * _float(v))


# --------------------------------------------------------------------------------------------
# Euler angles
# --------------------------------------------------------------------------------------------


def _elementary_quats(angles: NDArray, axes: tuple[int, int, int]) -> list[NDArray]:
    h = 0.5 * angles
    c = np.cos(h)
    s = np.sin(h)
    out = []
    for n, ax in enumerate(axes):
        q = np.zeros((*angles.shape[:-1], 4), dtype=angles.dtype)
        q[..., 0] = c[..., n]
        q[..., 1 + ax] = s[..., n]
        out.append(q)
    return out


def euler_to_quat(
    angles: ArrayLike,
    order: str,
    *,
    convention: Convention = "intrinsic",
    degrees: bool = False,
) -> NDArray[np.floating]:
    """Quaternions ``(..., 4)`` from Euler angles ``(..., 3)`` (see the module docstring for
    ``order`` and ``convention``)."""
    axes = check_order(order)
    intrinsic = _check_convention(convention)
    a = _float(angles)
    _check_last(a, 3, "Euler angles")
    if degrees:
        a = np.deg2rad(a)
    q0, q1, q2 = _elementary_quats(a, axes)
    if intrinsic:
        return quat_mul(quat_mul(q0, q1), q2)
    return quat_mul(quat_mul(q2, q1), q0)


def euler_to_matrix(
    angles: ArrayLike,
    order: str,
    *,
    convention: Convention = "intrinsic",
    degrees: bool = False,
) -> NDArray[np.floating]:
    """Rotation matrices ``(..., 3, 3)`` from Euler angles ``(..., 3)``."""
    axes = check_order(order)
    intrinsic = _check_convention(convention)
    a = _float(angles)
    _check_last(a, 3, "Euler angles")
    if degrees:
        a = np.deg2rad(a)
    c = np.cos(a)
    s = np.sin(a)
    mats = []
    for n, ax in enumerate(axes):
        m = np.zeros((*a.shape[:-1], 3, 3), dtype=a.dtype)
        i, j = (ax + 1) % 3, (ax + 2) % 3
        m[..., ax, ax] = 1.0
        m[..., i, i] = c[..., n]
        m[..., j, j] = c[..., n]
        m[..., i, j] = -s[..., n]
        m[..., j, i] = s[..., n]
        mats.append(m)
    if intrinsic:
        return mats[0] @ mats[1] @ mats[2]
    return mats[2] @ mats[1] @ mats[0]


def _wrap(a: NDArray) -> NDArray:
    """Wrap angles (radians) to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _wrap_near(a: NDArray, ref: NDArray) -> NDArray:
    """``a + 2 pi k`` closest to ``ref``."""
    return ref + _wrap(a - ref)


def euler_equivalent(
    angles: ArrayLike, order: str, *, degrees: bool = False
) -> NDArray[np.floating]:
    """The second Euler triple that gives the same rotation (same order and convention):
    ``(a + pi, pi - b, c + pi)`` for Tait-Bryan orders, ``(a + pi, -b, c + pi)`` for proper
    Euler orders (angles not wrapped)."""
    i, _, k = check_order(order)
    a = _float(angles)
    _check_last(a, 3, "Euler angles")
    half = 180.0 if degrees else np.pi
    out = a.copy()
    out[..., 0] = a[..., 0] + half
    out[..., 2] = a[..., 2] + half
    out[..., 1] = (half - a[..., 1]) if i != k else -a[..., 1]
    return out


def quat_to_euler(
    q: ArrayLike,
    order: str,
    *,
    convention: Convention = "intrinsic",
    degrees: bool = False,
    near: ArrayLike | None = None,
) -> NDArray[np.floating]:
    """Euler angles ``(..., 3)`` of quaternions ``(..., 4)``.

    Without ``near``: first and third angles in ``[-pi, pi)``, the middle one in
    ``[-pi/2, pi/2]`` (Tait-Bryan) or ``[0, pi]`` (proper Euler). At gimbal lock (middle angle at
    its limit) the first and third angles are not separable; the third is set to 0.

    With ``near`` (``(..., 3)``, same units): of all equivalent triples (both solutions, every
    ``2 pi`` shift of each angle) the one closest to ``near`` is returned, and at gimbal lock the
    first angle is taken from ``near``. This is how to keep Euler curves continuous or reproduce
    the angles a file stored.

    Implements the direct method of Bernardes & Viollet (2022), which is exact for all 12
    sequences and needs no special cases away from gimbal lock.
    """
    axes = check_order(order)
    intrinsic = _check_convention(convention)
    q = quat_normalize(q)
    # Work on the extrinsic sequence; intrinsic (a, b, c) == extrinsic reversed.
    i, j, k = axes[::-1] if intrinsic else axes
    proper = i == k
    if proper:
        k = 3 - i - j
    sign = float((i - j) * (j - k) * (k - i) // 2)
    w = q[..., 0]
    qi, qj, qk = q[..., 1 + i], q[..., 1 + j], q[..., 1 + k] * sign
    if proper:
        a, b, c, d = w, qi, qj, qk
    else:
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    t2 = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    lock0 = np.abs(t2) < _GIMBAL_EPS
    lockpi = np.abs(t2 - np.pi) < _GIMBAL_EPS
    first = half_sum - half_diff  # angle about axis i (applied first)
    third = half_sum + half_diff  # angle about axis k, before the Tait-Bryan sign
    # Gimbal lock: only first + third (middle angle 0) or third - first (middle angle pi) is
    # defined. The user's third angle is set to zero: in the extrinsic working sequence that
    # is `first` when the user asked for intrinsic angles (the order is reversed), else `third`.
    locked = lock0 | lockpi
    if intrinsic:
        first = np.where(locked, 0.0, first)
        third = np.where(lock0, 2.0 * half_sum, np.where(lockpi, 2.0 * half_diff, third))
    else:
        third = np.where(locked, 0.0, third)
        first = np.where(lock0, 2.0 * half_sum, np.where(lockpi, -2.0 * half_diff, first))
    if not proper:
        third = third * sign
        t2 = t2 - 0.5 * np.pi
    first = _wrap(first)
    third = _wrap(third)
    out = np.stack([third, t2, first], -1) if intrinsic else np.stack([first, t2, third], -1)
    if near is not None:
        out = _closest_euler(out, q, order, convention, locked, _float(near), degrees)
        return np.rad2deg(out) if degrees else out
    return np.rad2deg(out) if degrees else out


def _closest_euler(
    ang: NDArray,
    q: NDArray,
    order: str,
    convention: Convention,
    locked: NDArray,
    near: NDArray,
    degrees: bool,
) -> NDArray:
    near = np.deg2rad(near) if degrees else near
    near = np.broadcast_to(near, ang.shape)
    alt = euler_equivalent(ang, order)
    ang = _wrap_near(ang, near)
    alt = _wrap_near(alt, near)
    d0 = np.sum((ang - near) ** 2, axis=-1)
    d1 = np.sum((alt - near) ** 2, axis=-1)
    best = np.where((d1 < d0)[..., None], alt, ang)
    if np.any(locked):
        # First angle free: take it from `near` and solve the third from the residual rotation.
        axes = check_order(order)
        first = near[..., 0]
        qa = np.zeros(q.shape, dtype=q.dtype)
        qa[..., 0] = np.cos(0.5 * first)
        qa[..., 1 + axes[0]] = np.sin(0.5 * first)
        qb = np.zeros(q.shape, dtype=q.dtype)
        qb[..., 0] = np.cos(0.5 * best[..., 1])
        qb[..., 1 + axes[1]] = np.sin(0.5 * best[..., 1])
        if convention == "intrinsic":  # q = qa qb qc  ->  qc = (qa qb)^-1 q
            res = quat_mul(quat_conjugate(quat_mul(qa, qb)), q)
        else:  # q = qc qb qa  ->  qc = q (qb qa)^-1
            res = quat_mul(q, quat_conjugate(quat_mul(qb, qa)))
        third = 2.0 * np.arctan2(res[..., 1 + axes[2]], res[..., 0])
        fixed = np.stack([first, best[..., 1], _wrap_near(third, near[..., 2])], -1)
        best = np.where(locked[..., None], fixed, best)
    return best


def matrix_to_euler(
    m: ArrayLike,
    order: str,
    *,
    convention: Convention = "intrinsic",
    degrees: bool = False,
    near: ArrayLike | None = None,
) -> NDArray[np.floating]:
    """Euler angles of rotation matrices ``(..., 3, 3)``; see :func:`quat_to_euler`."""
    return quat_to_euler(
        matrix_to_quat(m), order, convention=convention, degrees=degrees, near=near
    )
