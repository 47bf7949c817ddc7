"""Forward kinematics: from local joint rotations to world segment frames and joint positions.

For joint ``j`` with parent ``p``, local rotation ``q_j`` and local translation ``t_j`` (its
offset, or a per-frame translation when the joint has position channels; the root's translation
is the root position)::

    R_j = R_p @ R(q_j)            world orientation of segment j
    x_j = x_p + R_p @ t_j         world position of joint j (origin of segment j's frame)

and for a root (``p = -1``) ``R_j = R(q_j)``, ``x_j = t_j``. An end site ``e`` on segment ``s``
with offset ``o_e`` is at ``x_s + R_s @ o_e``.

The batched functions take arrays with any leading shape (frames, batches, ...) and run a
compiled loop over joints and frames (see :mod:`animkit._kernels`).
:func:`forward_kinematics_recursive` is the course's recursive form for one posture, kept as a
readable reference that the tests compare against the batched one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels
from .errors import MotionError
from .rotations import matrix_to_quat, quat_conjugate, quat_mul, quat_to_matrix, quat_to_rotvec

if TYPE_CHECKING:
    from .skeleton import Skeleton

__all__ = [
    "SegmentFrames",
    "angular_velocities",
    "end_site_positions",
    "forward_kinematics",
    "forward_kinematics_arrays",
    "forward_kinematics_into",
    "forward_kinematics_recursive",
    "frames_buffer",
    "joint_positions_arrays",
    "joint_velocities",
    "local_rotations",
    "world_rotations",
]


@dataclass(frozen=True, eq=False)
class SegmentFrames:
    """World frames of every segment.

    Attributes:
        rotations: ``(..., J, 3, 3)`` world orientation of each segment (columns are the
            segment's axes in world coordinates). For motions with joint scales (glTF) this is
            the full linear part, rotation times scale.
        positions: ``(..., J, 3)`` world position of each segment frame's origin, i.e. of the
            joint at its root-side end.
    """

    rotations: NDArray[np.float64]
    positions: NDArray[np.float64]

    @property
    def matrices(self) -> NDArray[np.float64]:
        """``(..., J, 4, 4)`` homogeneous segment-to-world matrices."""
        shape = self.positions.shape[:-1]
        m = np.zeros((*shape, 4, 4))
        m[..., :3, :3] = self.rotations
        m[..., :3, 3] = self.positions
        m[..., 3, 3] = 1.0
        return m

    @property
    def quaternions(self) -> NDArray[np.float64]:
        """``(..., J, 4)`` world orientations as unit quaternions (w, x, y, z); any scale is
        removed first."""
        m = self.rotations
        n = np.linalg.norm(m, axis=-2, keepdims=True)
        return matrix_to_quat(m / np.where(n > 0, n, 1.0))

    def transform_points(self, segment: ArrayLike, points: ArrayLike) -> NDArray[np.float64]:
        """World positions of ``points (..., N, 3)`` fixed in segments ``segment (N,)``."""
        seg = np.asarray(segment, dtype=np.int64)
        pts = np.asarray(points, dtype=np.float64)
        r = self.rotations[..., seg, :, :]
        return self.positions[..., seg, :] + np.einsum("...ij,...j->...i", r, pts)


def _prepare(
    skeleton: Skeleton,
    rotations: ArrayLike,
    root_positions: ArrayLike,
    translations: ArrayLike | None,
    scales: ArrayLike | None = None,
) -> tuple[NDArray, NDArray, NDArray, bool, tuple[int, ...], NDArray | None]:
    j = len(skeleton)
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim < 2 or rot.shape[-2:] != (j, 4):
        raise MotionError(f"rotations must have shape (..., {j}, 4), got {rot.shape}")
    lead = rot.shape[:-2]
    rp = np.asarray(root_positions, dtype=np.float64)
    try:
        rp = np.broadcast_to(rp, (*lead, 3))
    except ValueError:
        raise MotionError(
            f"root_positions must have shape (..., 3) matching {lead}, got {rp.shape}"
        ) from None
    n = int(np.prod(lead, dtype=np.int64))
    rot2 = np.ascontiguousarray(rot.reshape(n, j, 4))
    rp2 = np.ascontiguousarray(rp.reshape(n, 3))
    if translations is None:
        tr2 = np.empty((0, 0, 3))
        use = False
    else:
        tr = np.asarray(translations, dtype=np.float64)
        try:
            tr = np.broadcast_to(tr, (*lead, j, 3))
        except ValueError:
            raise MotionError(
                f"translations must have shape (..., {j}, 3), got {tr.shape}"
            ) from None
        tr2 = np.ascontiguousarray(tr.reshape(n, j, 3))
        use = True
    sc2 = None
    if scales is not None:
        sc = np.asarray(scales, dtype=np.float64)
        try:
            sc = np.broadcast_to(sc, (*lead, j, 3))
        except ValueError:
            raise MotionError(f"scales must have shape (..., {j}, 3), got {sc.shape}") from None
        sc2 = np.ascontiguousarray(sc.reshape(n, j, 3))
    return rot2, rp2, tr2, use, lead, sc2


def _affine(skeleton, rot, rp, tr, use, sc) -> NDArray:
    out = np.empty((rot.shape[0], rot.shape[1], 3, 4))
    _kernels.fk_affine(rot, rp, tr, use, sc, skeleton.offsets, skeleton.parents, out)
    return out


def forward_kinematics_arrays(
    skeleton: Skeleton,
    rotations: ArrayLike,
    root_positions: ArrayLike,
    translations: ArrayLike | None = None,
    scales: ArrayLike | None = None,
    *,
    out: SegmentFrames | None = None,
) -> SegmentFrames:
    """World segment frames from local rotations.

    Args:
        skeleton: the skeleton (parents and offsets).
        rotations: ``(..., J, 4)`` unit local rotations; joint 0's is the root orientation.
        root_positions: ``(..., 3)`` world position of joint 0.
        translations: optional ``(..., J, 3)`` local translations replacing the offsets of
            joints > 0 (for skeletons with animated translations).
        scales: optional ``(..., J, 3)`` local scale of each segment frame (glTF's ``S`` in
            ``T R S``); it scales the segment's geometry and its children's offsets.
        out: optional caller-owned buffers to write into (see :func:`forward_kinematics_into`;
            not with ``scales``).
    """
    if out is not None:
        if scales is not None:
            raise MotionError("forward_kinematics_arrays: out= does not take joint scales")
        return forward_kinematics_into(skeleton, rotations, root_positions, translations, out=out)
    rot, rp, tr, use, lead, sc = _prepare(skeleton, rotations, root_positions, translations, scales)
    n, j = rot.shape[:2]
    if sc is not None:
        m = _affine(skeleton, rot, rp, tr, use, sc)
        return SegmentFrames(
            m[..., :3].reshape(*lead, j, 3, 3), np.ascontiguousarray(m[..., 3]).reshape(*lead, j, 3)
        )
    out_r = np.empty((n, j, 3, 3))
    out_p = np.empty((n, j, 3))
    _kernels.fk_frames(
        rot, rp, tr, use, skeleton.offsets, skeleton.parents, np.arange(j), out_r, out_p
    )
    return SegmentFrames(out_r.reshape(*lead, j, 3, 3), out_p.reshape(*lead, j, 3))


def forward_kinematics_into(
    skeleton: Skeleton,
    rotations: ArrayLike,
    root_positions: ArrayLike,
    translations: ArrayLike | None = None,
    *,
    out: SegmentFrames,
    start: str | int | None = None,
) -> SegmentFrames:
    """Forward kinematics as a job over caller-owned buffers (ozz's local-to-model job).

    Writes the world frames into ``out.rotations`` ``(..., J, 3, 3)`` and ``out.positions``
    ``(..., J, 3)`` (C-contiguous float64 arrays the caller allocated, e.g. with
    :func:`frames_buffer`) and returns ``out``. Nothing else is allocated for them, so an
    IK loop can call it every iteration.

    With ``start`` (a joint name or index) only that joint and the joints below it are
    recomputed, from the frame of its parent already in ``out``: after an IK step changes
    the joints of one chain, only that sub-tree is updated. The result equals a full
    recomputation (tests check this).

    Arguments as :func:`forward_kinematics_arrays` (no joint scales here).
    """
    rot, rp, tr, use, lead, _ = _prepare(skeleton, rotations, root_positions, translations)
    n, j = rot.shape[:2]
    r_out, p_out = out.rotations, out.positions
    for arr, tail, what in ((r_out, (j, 3, 3), "rotations"), (p_out, (j, 3), "positions")):
        if (
            not isinstance(arr, np.ndarray)
            or arr.dtype != np.float64
            or not arr.flags.c_contiguous
            or not arr.flags.writeable
            or arr.shape != (*lead, *tail)
        ):
            raise MotionError(
                f"out.{what} must be a writeable C-contiguous float64 array of shape "
                f"{(*lead, *tail)}, got {getattr(arr, 'shape', None)}"
            )
    if start is None:
        joints = np.arange(j)
    else:
        s = skeleton.index(start)
        joints = np.array((s, *skeleton.descendants(s)), dtype=np.int64)
    _kernels.fk_frames(
        rot,
        rp,
        tr,
        use,
        skeleton.offsets,
        skeleton.parents,
        joints,
        r_out.reshape(n, j, 3, 3),
        p_out.reshape(n, j, 3),
    )
    return out


def frames_buffer(skeleton: Skeleton, shape: tuple[int, ...] = ()) -> SegmentFrames:
    """Uninitialised output buffers for :func:`forward_kinematics_into`: rotations
    ``(*shape, J, 3, 3)`` and positions ``(*shape, J, 3)``."""
    j = len(skeleton)
    return SegmentFrames(np.empty((*shape, j, 3, 3)), np.empty((*shape, j, 3)))


def local_rotations(skeleton: Skeleton, world_rotations: ArrayLike) -> NDArray[np.float64]:
    """Inverse forward kinematics of orientations: ``(..., J, 4)`` local joint rotations from
    world segment orientations ``(..., J, 4)`` (unit quaternions, w x y z), the inverse of the
    rotation part of FK: ``q_j = conj(W_parent) * W_j`` (roots: ``q_j = W_j``)."""
    w = np.asarray(world_rotations, dtype=np.float64)
    j = len(skeleton)
    if w.ndim < 2 or w.shape[-2:] != (j, 4):
        raise MotionError(f"world_rotations must have shape (..., {j}, 4), got {w.shape}")
    par = skeleton.parents
    has = par >= 0
    out = np.array(w)
    out[..., has, :] = quat_mul(quat_conjugate(w[..., par[has], :]), w[..., has, :])
    return out


def world_rotations(skeleton: Skeleton, local: ArrayLike) -> NDArray[np.float64]:
    """``(..., J, 4)`` world segment orientations from local joint rotations ``(..., J, 4)``
    (the rotation part of forward kinematics, as quaternions)."""
    q = np.asarray(local, dtype=np.float64)
    j = len(skeleton)
    if q.ndim < 2 or q.shape[-2:] != (j, 4):
        raise MotionError(f"local rotations must have shape (..., {j}, 4), got {q.shape}")
    out = np.array(q)
    for i, p in enumerate(skeleton.parents):  # parents come before children
        if p >= 0:
            out[..., i, :] = quat_mul(out[..., p, :], q[..., i, :])
    return out


def joint_positions_arrays(
    skeleton: Skeleton,
    rotations: ArrayLike,
    root_positions: ArrayLike,
    translations: ArrayLike | None = None,
    scales: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """``(..., J, 3)`` world joint positions; arguments as :func:`forward_kinematics_arrays`.
    Cheaper than computing full frames."""
    rot, rp, tr, use, lead, sc = _prepare(skeleton, rotations, root_positions, translations, scales)
    n, j = rot.shape[:2]
    if sc is not None:
        return np.ascontiguousarray(_affine(skeleton, rot, rp, tr, use, sc)[..., 3]).reshape(
            *lead, j, 3
        )
    out = np.empty((n, j, 3))
    _kernels.fk_positions(rot, rp, tr, use, skeleton.offsets, skeleton.parents, out)
    return out.reshape(*lead, j, 3)


def _state(obj: Any) -> tuple[Skeleton, NDArray, NDArray, NDArray | None, NDArray | None]:
    """Skeleton and arrays of a Motion or Posture."""
    if hasattr(obj, "root_positions"):
        return obj.skeleton, obj.rotations, obj.root_positions, obj.translations, obj.scales
    if hasattr(obj, "root_position"):
        return obj.skeleton, obj.rotations, obj.root_position, obj.translations, obj.scales
    raise TypeError(f"expected a Motion or Posture, got {type(obj).__name__}")


def forward_kinematics(motion: Any) -> SegmentFrames:
    """World segment frames of a :class:`~animkit.Motion` (``(F, J, ...)``) or a
    :class:`~animkit.Posture` (``(J, ...)``)."""
    return forward_kinematics_arrays(*_state(motion))


def end_site_positions(skeleton: Skeleton, frames: SegmentFrames) -> NDArray[np.float64]:
    """``(..., E, 3)`` world end-site positions from segment frames."""
    if skeleton.num_end_sites == 0:
        return np.zeros((*frames.positions.shape[:-2], 0, 3))
    return frames.transform_points(skeleton.end_site_parents, skeleton.end_site_offsets)


def forward_kinematics_recursive(posture: Any) -> SegmentFrames:
    """The course's recursive forward kinematics for one posture (reference implementation).

    Starting at each root segment, the frame of a child segment is the parent's frame moved to
    the attachment point of the joint between them and turned by the joint's rotation::

        visit(segment, R, x):
            record (R, x) for segment
            for each joint to a child segment c, attached at point a in this segment:
                visit(c, R @ rot(joint), x + R @ a)
    """
    skeleton = posture.skeleton
    rot = np.asarray(posture.rotations, dtype=np.float64)
    if rot.shape != (len(skeleton), 4):
        raise MotionError("forward_kinematics_recursive takes a single posture")
    mats = quat_to_matrix(rot)
    if posture.scales is not None:
        mats = mats * np.asarray(posture.scales)[:, None, :]  # R @ diag(s)
    trans = posture.translations
    out_r = np.zeros((len(skeleton), 3, 3))
    out_p = np.zeros((len(skeleton), 3))

    def attachment(parent_seg: int, k: int, child: int) -> NDArray:
        if trans is not None:
            return np.asarray(trans[child])
        return skeleton.segments[parent_seg].joint_positions[k]

    def visit(seg: int, r: NDArray, x: NDArray) -> None:
        out_r[seg] = r
        out_p[seg] = x
        segment = skeleton.segments[seg]
        for k, child in enumerate(segment.joints[1:], start=1):
            a = attachment(seg, k, child)
            visit(child, r @ mats[child], x + r @ a)

    for root in skeleton.roots:
        base = (
            np.asarray(posture.root_position)
            if root == 0
            else (np.asarray(trans[root]) if trans is not None else skeleton.offsets[root])
        )
        visit(root, mats[root], base.astype(np.float64))
    return SegmentFrames(out_r, out_p)


def joint_velocities(positions: ArrayLike, frame_time: float) -> NDArray[np.float64]:
    """Linear velocities ``(F, ..., 3)`` in units per second of positions ``(F, ..., 3)``
    sampled every ``frame_time`` seconds (central differences inside, one-sided at the ends;
    zeros for a single frame)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 2:
        return np.zeros_like(p)
    return np.gradient(p, float(frame_time), axis=0)


def angular_velocities(rotations: ArrayLike, frame_time: float) -> NDArray[np.float64]:
    """Angular velocities ``(F, ..., 3)`` in radians per second (rotation vectors, in the
    frame the rotations are expressed in) of rotations ``(F, ..., 4)`` sampled every
    ``frame_time`` seconds. Uses ``log(q_{f+1} q_f^-1)`` between neighbours, averaged at inner
    frames."""
    q = np.asarray(rotations, dtype=np.float64)
    if q.shape[0] < 2:
        return np.zeros((*q.shape[:-1], 3))
    d = quat_to_rotvec(quat_mul(q[1:], quat_conjugate(q[:-1]))) / float(frame_time)
    out = np.empty((*q.shape[:-1], 3))
    out[0] = d[0]
    out[-1] = d[-1]
    out[1:-1] = 0.5 * (d[1:] + d[:-1])
    return out
