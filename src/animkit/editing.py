"""Editing motions: joining, mirroring, scaling, changes of axes and units.

Functions over :class:`~animkit.Motion` that return new motions (a Motion is data; operations
live in modules named for them). Sampling and resampling stay on the clip itself.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import AnimkitWarning, MotionError
from .kinematics import joint_positions_arrays, local_rotations, world_rotations
from .motion import Motion
from .rotations import matrix_to_quat, quat_conjugate, quat_mul, quat_to_matrix

__all__ = ["concatenate", "convert", "mirror", "scale", "transform", "up_axis_matrix"]


def concatenate(motions: Sequence[Motion], name: str | None = None) -> Motion:
    """Frames of ``motions`` one after the other (no alignment; the connection and
    transition operations do that). All must share the skeleton and the frame time."""
    motions = list(motions)
    if not motions:
        raise MotionError("concatenate needs at least one motion")
    first = motions[0]
    for m in motions[1:]:
        if not (m.skeleton is first.skeleton or m.skeleton.is_equivalent(first.skeleton)):
            raise MotionError(
                f"cannot concatenate motions of different skeletons ({m.skeleton!r} vs "
                f"{first.skeleton!r})"
            )
        if abs(m.frame_time - first.frame_time) > 1e-9 * first.frame_time:
            raise MotionError(
                f"cannot concatenate motions with frame times {first.frame_time} and "
                f"{m.frame_time}; resample one first"
            )
    tr = None
    if any(m.translations is not None for m in motions):
        tr = np.concatenate([m.local_translations() for m in motions])
    sc = None
    if any(m.scales is not None for m in motions):
        sc = np.concatenate([m.local_scales() for m in motions])
    return Motion(
        first.skeleton,
        np.concatenate([m.rotations for m in motions]),
        np.concatenate([m.root_positions for m in motions]),
        first.frame_time,
        translations=tr,
        scales=sc,
        name=first.name if name is None else name,
    )


def _kabsch(src: NDArray, dst: NDArray) -> tuple[NDArray, float]:
    """Rotation ``A`` (3, 3) minimising ``|A @ src_i - dst_i|`` over the rows, and the largest
    residual. With one non-zero vector the shortest-arc rotation is taken (no roll)."""
    keep = (np.linalg.norm(src, axis=-1) > 1e-12) & (np.linalg.norm(dst, axis=-1) > 1e-12)
    src, dst = src[keep], dst[keep]
    if len(src) == 0:
        return np.eye(3), 0.0
    if len(src) == 1 or np.linalg.matrix_rank(src, tol=1e-9 * np.abs(src).max()) < 2:
        from .rotations import quat_between

        a = quat_to_matrix(quat_between(src[0], dst[0]))
    else:
        h = src.T @ dst
        u, _, vt = np.linalg.svd(h)
        d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
        a = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return a, float(np.abs(src @ a.T - dst).max())


def mirror(motion: Motion, axis: str = "x", pairs: ArrayLike | None = None) -> Motion:
    """The left/right mirror image: reflected across the plane through the origin normal to
    ``axis`` (``"x"`` for a Y-up character that faces +Z), left and right joints swapped
    (``pairs``: ``(J,)`` counterpart index, default from the names).

    World joint positions of the result are the reflected positions of the counterparts,
    exactly, on the same skeleton, whenever its two sides are congruent, even when the left
    and right segments' local frames differ by a roll (files whose bones all point along the
    local +X, as Maya writes them): each segment gets the constant rotation that maps its
    counterpart's child offsets onto its own. With the course's symmetric skeletons that
    rotation is the identity and a local rotation ``(w, v)`` simply becomes ``(w, -M v)``.
    When the sides are not congruent (a bone longer on one side) a warning gives the error.
    """
    a = "xyz".index(axis.lower()) if isinstance(axis, str) and axis.lower() in "xyz" else None
    if a is None or len(axis) != 1:
        raise MotionError(f"mirror axis must be 'x', 'y' or 'z', got {axis!r}")
    sk = motion.skeleton
    j = len(sk)
    perm = sk.mirror_indices() if pairs is None else np.asarray(pairs, dtype=np.int64)
    if perm.shape != (j,) or not np.array_equal(np.sort(perm), np.arange(j)):
        raise MotionError("mirror pairs must be a permutation of the joint indices")
    m = np.ones(3)
    m[a] = -1.0
    # the child offsets of each segment (translations: use frame 0's)
    off = (
        np.asarray(motion.local_translations()[0])
        if motion.translations is not None
        else (sk.offsets)
    )
    children: list[list[int]] = [[] for _ in range(j)]
    for c, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(c)
    # correction A_k in segment k: A_k @ off_c = M @ off_perm(c) for the children c of k
    corr = np.broadcast_to(np.eye(3), (j, 3, 3)).copy()
    for k in range(j):
        src = np.array([off[c] for c in children[k]] + [e.offset for e in _end_sites(sk, k)])
        dst_rows = []
        for c in children[k]:
            dst_rows.append(m * off[perm[c]])
        for e in _end_sites(sk, k):
            partner = _end_sites(sk, int(perm[k]))
            dst_rows.append(m * (partner[0].offset if partner else e.offset))
        if not len(src):
            continue
        dst = np.array(dst_rows)
        corr[k], _ = _kabsch(src, dst)
    # world orientations: W'_k = M W_perm(k) M A_k (a proper rotation)
    w = world_rotations(sk, motion.rotations)
    qm = np.concatenate([[1.0], -m])  # quaternion of M R M is (w, -M v)
    w_m = w[:, perm] * qm
    w_new = quat_mul(w_m, matrix_to_quat(corr))
    rot = local_rotations(sk, w_new)
    root = motion.root_positions * m
    tr = None
    if motion.translations is not None:
        # a translated joint c lives in its parent's corrected frame: A_p^T M t_perm(c)
        t_m = motion.translations[:, perm] * m
        a_par = corr[np.maximum(sk.parents, 0)]
        tr = np.einsum("jki,fjk->fji", a_par, t_m)
    sc = None if motion.scales is None else motion.scales[:, perm]
    out = Motion(sk, rot, root, motion.frame_time, translations=tr, scales=sc, name=motion.name)
    # the check is the definition: FK of the result against the reflected input (some frames)
    idx = np.unique(np.linspace(0, motion.num_frames - 1, min(motion.num_frames, 16)).astype(int))
    err = float(np.abs(_positions(out, idx)[:, perm] * m - _positions(motion, idx)).max())
    if err > 1e-3 * max(sk.height(), 1e-12):
        warnings.warn(
            f"mirror: skeleton {sk.name!r} is not left/right symmetric about the {axis} plane: "
            f"mirrored joints are up to {err:.4g} units ({err / max(sk.height(), 1e-12):.2%} of "
            f"the body's height) from the reflected ones; the mirrored motion is approximate",
            AnimkitWarning,
            stacklevel=2,
        )
    return out


def _positions(motion: Motion, idx: NDArray) -> NDArray:
    tr = None if motion.translations is None else motion.translations[idx]
    sc = None if motion.scales is None else motion.scales[idx]
    return joint_positions_arrays(
        motion.skeleton, motion.rotations[idx], motion.root_positions[idx], tr, sc
    )


def _end_sites(sk, k: int):
    return sk.segments[k].end_sites


def scale(motion: Motion, factor: float) -> Motion:
    """Every length (offsets, root positions, translations) multiplied by ``factor``."""
    f = float(factor)
    if not np.isfinite(f) or f <= 0:
        raise MotionError(f"scale factor must be a positive number, got {factor!r}")
    tr = None if motion.translations is None else motion.translations * f
    return Motion(
        motion.skeleton.scaled(f),
        motion.rotations,
        motion.root_positions * f,
        motion.frame_time,
        translations=tr,
        scales=motion.scales,
        name=motion.name,
    )


def transform(motion: Motion, matrix: ArrayLike) -> Motion:
    """The motion expressed in other axes: a change of basis by the rotation ``matrix``
    ``(3, 3)`` applied to offsets, positions and (by conjugation) every local rotation, so
    that world positions become ``matrix @ x`` and the rest pose turns with them."""
    mat = np.asarray(matrix, dtype=np.float64)
    if (
        mat.shape != (3, 3)
        or not np.allclose(mat @ mat.T, np.eye(3), atol=1e-9)
        or np.linalg.det(mat) < 0
    ):
        raise MotionError("transform() needs a proper rotation matrix (3, 3)")
    q = matrix_to_quat(mat)
    rot = quat_mul(quat_mul(q, motion.rotations), quat_conjugate(q))
    tr = None if motion.translations is None else motion.translations @ mat.T
    sc = None
    if motion.scales is not None:
        permuting = np.allclose(np.abs(mat), np.round(np.abs(mat)), atol=1e-12)
        if not permuting and not np.allclose(motion.scales, motion.scales[..., :1], atol=1e-9):
            raise MotionError("transform(): non-uniform joint scales need an axis-permuting matrix")
        sc = motion.scales @ np.abs(mat).T
    return Motion(
        motion.skeleton.transformed(mat),
        rot,
        motion.root_positions @ mat.T,
        motion.frame_time,
        translations=tr,
        scales=sc,
        name=motion.name,
    )


def up_axis_matrix(up: str) -> NDArray[np.float64]:
    """The rotation taking a file's ``up`` axis to animkit's +Y. ``up`` is ``"x"``, ``"y"``,
    ``"z"`` or one of them signed (``"-y"``, ``"+z"``): ``"y"`` is the identity, ``"z"`` is
    -90 degrees about X (``(x, y, z) -> (x, z, -y)``, the Blender/Z-up to Y-up conversion),
    ``"x"`` is +90 degrees about Z (``(x, y, z) -> (-y, x, z)``), ``"-y"`` is 180 degrees
    about X, ``"-z"`` +90 degrees about X and ``"-x"`` -90 degrees about Z."""
    key = str(up).lower().replace(" ", "")
    mats = {
        "y": np.eye(3),
        "z": np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]),
        "x": np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]]),
        "-y": np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]),
        "-z": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]),
        "-x": np.array([[0, 1.0, 0], [-1.0, 0, 0], [0, 0, 1.0]]),
    }
    key = key[1:] if key.startswith("+") else key
    if key not in mats:
        raise MotionError(f"up axis must be x, y, z, -x, -y or -z, got {up!r}")
    return mats[key]


def convert(motion: Motion, *, scale: float | None = None, up: str | None = None) -> Motion:
    """Convert units and axes at a file boundary: multiply lengths by ``scale`` and turn the
    file's ``up`` axis into animkit's +Y. Returns ``motion`` itself when there is nothing to
    do (keeping the file provenance)."""
    out = motion
    if scale is not None and float(scale) != 1.0:
        out = globals()["scale"](out, scale)
    if up is not None:
        mat = up_axis_matrix(up)
        if not np.array_equal(mat, np.eye(3)):
            out = transform(out, mat)
    return out
