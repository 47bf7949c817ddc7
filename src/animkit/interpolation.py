"""Posture interpolation, weighted rotation means, and keyframes from mocap.

* :func:`interpolate`: two postures (or two equal-length motions, frame by frame) by per-joint
  slerp on the shortest arc and a linear root position.
* :func:`blend`: many postures (or motions) with weights: per joint the weighted *Karcher* mean
  on the rotation group, the rotation ``m`` with ``sum_i w_i log(m^-1 q_i) = 0``, found by
  iterating in the tangent space at the current estimate (unlike a normalised weighted sum of
  quaternions, and unlike the chordal L2 mean of :func:`animkit.rotations.quat_average`, which
  is only its starting point). Root orientation likewise; positions, translations and scales
  linearly. :func:`blend_rotations` is the array form, over stacked frames.
* :func:`reduce_keyframes`: a :class:`~animkit.KeyframeMotion` with few keys whose joint
  positions stay within a tolerance of a motion's.

Weights are checked (finite, non-negative, not all zero) and normalised to sum to 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from .clip import locate
from .errors import MotionError
from .kinematics import joint_positions_arrays
from .motion import (
    KeyframeMotion,
    Motion,
    Posture,
    catmull_rom_tangents,
    hermite_arrays,
    squad_arrays,
)
from .rotations import quat_slerp, quat_unroll
from .skeleton import Skeleton

__all__ = [
    "blend",
    "blend_rotations",
    "check_weights",
    "interpolate",
    "reduce_keyframes",
]

_KARCHER_TOL = 1e-13  # radians: stop when the tangent-space step is below this
_KARCHER_ITERS = 100
_POWER_ITERS = 50


# ------------------------------------------------------------------------------------------
# compiled kernels (private; no state)
# ------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, error_model="numpy")
def _slerp_kernel(a, b, w, out):  # pragma: no cover - compiled
    """out[f, j] = slerp(a[f, j], b[f, j], w[f]) on the shortest arc; (F, J, 4) arrays."""
    nf, nj = a.shape[0], a.shape[1]
    for f in range(nf):
        t = w[f]
        for j in range(nj):
            a0, a1, a2, a3 = a[f, j, 0], a[f, j, 1], a[f, j, 2], a[f, j, 3]
            b0, b1, b2, b3 = b[f, j, 0], b[f, j, 1], b[f, j, 2], b[f, j, 3]
            d = a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3
            if d < 0.0:
                d = -d
                b0, b1, b2, b3 = -b0, -b1, -b2, -b3
            if d > 1.0 - 1e-12:
                ka = 1.0 - t
                kb = t
            else:
                th = math.acos(d)
                s = math.sqrt(1.0 - d * d)
                ka = math.sin((1.0 - t) * th) / s
                kb = math.sin(t * th) / s
            o0 = ka * a0 + kb * b0
            o1 = ka * a1 + kb * b1
            o2 = ka * a2 + kb * b2
            o3 = ka * a3 + kb * b3
            n = 1.0 / math.sqrt(o0 * o0 + o1 * o1 + o2 * o2 + o3 * o3)
            out[f, j, 0] = o0 * n
            out[f, j, 1] = o1 * n
            out[f, j, 2] = o2 * n
            out[f, j, 3] = o3 * n


@njit(cache=True, nogil=True, error_model="numpy")
def _karcher_kernel(q, w, tol, iters, out, steps):  # pragma: no cover - compiled
    """Weighted Karcher means: q (B, N, J, 4) unit quaternions, w (B, N) weights summing to 1,
    out (B, J, 4); steps (B, J) receives the iterations used."""
    nb, nn, nj = q.shape[0], q.shape[1], q.shape[2]
    for bi in range(nb):
        # reference: the heaviest input (its hemisphere starts the mean)
        ref = 0
        for i in range(nn):
            if w[bi, i] > w[bi, ref]:
                ref = i
        for j in range(nj):
            r0, r1, r2, r3 = q[bi, ref, j, 0], q[bi, ref, j, 1], q[bi, ref, j, 2], q[bi, ref, j, 3]
            m0 = m1 = m2 = m3 = 0.0
            for i in range(nn):
                s = 1.0
                if (
                    r0 * q[bi, i, j, 0]
                    + r1 * q[bi, i, j, 1]
                    + r2 * q[bi, i, j, 2]
                    + (r3 * q[bi, i, j, 3])
                    < 0.0
                ):
                    s = -1.0
                wi = w[bi, i] * s
                m0 += wi * q[bi, i, j, 0]
                m1 += wi * q[bi, i, j, 1]
                m2 += wi * q[bi, i, j, 2]
                m3 += wi * q[bi, i, j, 3]
            n = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2 + m3 * m3)
            if n < 1e-12:  # weights cancel (inputs spread over a half-turn): start at ref
                m0, m1, m2, m3 = r0, r1, r2, r3
            else:
                m0, m1, m2, m3 = m0 / n, m1 / n, m2 / n, m3 / n
            # start at the chordal L2 mean (principal eigenvector of sum_i w_i q_i q_i^T, by
            # power iteration from the aligned sum): in the basin of the global Karcher mean
            for _ in range(_POWER_ITERS):
                p0 = p1 = p2 = p3 = 0.0
                for i in range(nn):
                    q0, q1, q2, q3 = q[bi, i, j, 0], q[bi, i, j, 1], q[bi, i, j, 2], q[bi, i, j, 3]
                    d = w[bi, i] * (q0 * m0 + q1 * m1 + q2 * m2 + q3 * m3)
                    p0 += d * q0
                    p1 += d * q1
                    p2 += d * q2
                    p3 += d * q3
                n = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
                if n < 1e-300:
                    break
                p0, p1, p2, p3 = p0 / n, p1 / n, p2 / n, p3 / n
                change = abs(p0 - m0) + abs(p1 - m1) + abs(p2 - m2) + abs(p3 - m3)
                m0, m1, m2, m3 = p0, p1, p2, p3
                if change < 1e-4:
                    break
            it = 0
            while it < iters:
                it += 1
                g0 = g1 = g2 = 0.0
                for i in range(nn):
                    q0, q1, q2, q3 = q[bi, i, j, 0], q[bi, i, j, 1], q[bi, i, j, 2], q[bi, i, j, 3]
                    # e = conj(m) * q_i
                    e0 = m0 * q0 + m1 * q1 + m2 * q2 + m3 * q3
                    e1 = m0 * q1 - m1 * q0 - m2 * q3 + m3 * q2
                    e2 = m0 * q2 + m1 * q3 - m2 * q0 - m3 * q1
                    e3 = m0 * q3 - m1 * q2 + m2 * q1 - m3 * q0
                    if e0 < 0.0:
                        e0, e1, e2, e3 = -e0, -e1, -e2, -e3
                    sv = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
                    ang = 2.0 * math.atan2(sv, e0)
                    k = 2.0 + ang * ang / 12.0 if sv < 1e-8 else ang / sv
                    wi = w[bi, i] * k
                    g0 += wi * e1
                    g1 += wi * e2
                    g2 += wi * e3
                th = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
                # m <- m * exp(g) (g a rotation vector in m's frame)
                h = 0.5 * th
                c = math.cos(h)
                sk = 0.5 - th * th / 48.0 if th < 1e-6 else math.sin(h) / th
                d1, d2, d3 = sk * g0, sk * g1, sk * g2
                n0 = m0 * c - m1 * d1 - m2 * d2 - m3 * d3
                n1 = m0 * d1 + m1 * c + m2 * d3 - m3 * d2
                n2 = m0 * d2 - m1 * d3 + m2 * c + m3 * d1
                n3 = m0 * d3 + m1 * d2 - m2 * d1 + m3 * c
                nn_ = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
                m0, m1, m2, m3 = n0 / nn_, n1 / nn_, n2 / nn_, n3 / nn_
                if th < tol:
                    break
            if m0 < 0.0:
                m0, m1, m2, m3 = -m0, -m1, -m2, -m3
            out[bi, j, 0] = m0
            out[bi, j, 1] = m1
            out[bi, j, 2] = m2
            out[bi, j, 3] = m3
            steps[bi, j] = it


# ------------------------------------------------------------------------------------------
# checks
# ------------------------------------------------------------------------------------------


def check_weights(weights: ArrayLike, n: int, what: str = "weights") -> NDArray[np.float64]:
    """``weights`` as ``(..., n)`` float64 normalised to sum 1 along the last axis; raises
    :class:`~animkit.MotionError` naming ``what`` for a wrong length, NaN or infinite,
    negative, or all-zero weights."""
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionError(f"{what} must be numbers, got {weights!r}") from None
    if w.ndim == 0 or w.shape[-1] != n:
        raise MotionError(f"{what}: expected {n} weights (one per input), got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise MotionError(f"{what} must be finite (got NaN or infinity)")
    if np.any(w < 0):
        raise MotionError(f"{what} must be non-negative, got {w.min():g}")
    total = w.sum(axis=-1, keepdims=True)
    if np.any(total <= 0):
        raise MotionError(f"{what} sum to zero: at least one weight must be positive")
    return w / total


def _same_skeleton(items: Sequence, what: str) -> Skeleton:
    sk = items[0].skeleton
    for i, it in enumerate(items[1:], start=1):
        other = it.skeleton
        if other is not sk and not sk.same_topology(other):
            raise MotionError(
                f"{what}[{i}] is on a different skeleton ({other.name or 'unnamed'}, "
                f"{len(other)} joints) than {what}[0] ({sk.name or 'unnamed'}, {len(sk)} joints)"
            )
    return sk


def _local_translations(items: Sequence) -> list[NDArray] | None:
    """Per item local translations (offsets where absent), or None when no item has them."""
    if all(it.translations is None for it in items):
        return None
    return [it.local_translations() for it in items]


def _scales(items: Sequence, frames: bool) -> list[NDArray] | None:
    if all(it.scales is None for it in items):
        return None
    return [
        (it.local_scales() if frames else np.ones((len(it.skeleton), 3)))
        if it.scales is None
        else np.asarray(it.scales)
        for it in items
    ]


# ------------------------------------------------------------------------------------------
# interpolate / blend
# ------------------------------------------------------------------------------------------


def interpolate(a: Posture | Motion, b: Posture | Motion, w: ArrayLike) -> Posture | Motion:
    """Interpolate two postures, or two motions frame by frame.

    Args:
        a, b: two :class:`~animkit.Posture` or two :class:`~animkit.Motion` of the same length
            on the same skeleton (same joint names and parents).
        w: weight of ``b`` in ``[0, 1]`` (0 gives ``a``, 1 gives ``b``): a scalar, or for motions
            one per frame ``(F,)``.

    Returns:
        A Posture (or a Motion with ``a``'s frame time): each joint's rotation is slerped on the
        shortest arc (``q`` and ``-q`` are the same rotation), the root position, translations
        and scales are interpolated linearly.
    """
    if isinstance(a, Motion) != isinstance(b, Motion) or not isinstance(a, (Motion, Posture)):
        raise MotionError(
            "interpolate(a, b, w): a and b must both be Postures or both Motions, got "
            f"{type(a).__name__} and {type(b).__name__}"
        )
    _same_skeleton([a, b], "interpolate: (a, b)")
    motion = isinstance(a, Motion)
    if motion and a.num_frames != b.num_frames:
        raise MotionError(
            f"interpolate: motions a and b must have the same number of frames, got "
            f"{a.num_frames} and {b.num_frames} (resample or blend_motions them first)"
        )
    n = a.num_frames if motion else 1
    try:
        wa = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionError(f"interpolate: w must be a number, got {w!r}") from None
    if wa.ndim > 1 or (wa.ndim == 1 and wa.shape[0] != n):
        raise MotionError(f"interpolate: w must be a scalar or ({n},) per frame, got {wa.shape}")
    if not np.all(np.isfinite(wa)) or np.any((wa < 0) | (wa > 1)):
        raise MotionError("interpolate: w must be finite and within [0, 1]")
    wf = np.ascontiguousarray(np.broadcast_to(wa, (n,)))
    ra = np.ascontiguousarray(a.rotations).reshape(n, -1, 4)
    rb = np.ascontiguousarray(b.rotations).reshape(n, -1, 4)
    rot = np.empty_like(ra)
    _slerp_kernel(ra, rb, wf, rot)
    col = wf[:, None] if motion else wf[0]

    def lin(x, y):
        return x + col[..., None] * (y - x) if motion else x + wf[0] * (y - x)

    pa = a.root_positions if motion else a.root_position
    pb = b.root_positions if motion else b.root_position
    root = pa + (col * (pb - pa) if motion else wf[0] * (pb - pa))
    tr = _local_translations([a, b])
    trans = None if tr is None else lin(tr[0], tr[1])
    sc = _scales([a, b], motion)
    scales = None if sc is None else lin(sc[0], sc[1])
    if not motion:
        return Posture(a.skeleton, rot[0], root, trans, scales)
    name = f"{a.name}~{b.name}" if a.name or b.name else ""
    return Motion._from_owned(
        a.skeleton, rot, root, a.frame_time, translations=trans, scales=scales, name=name
    )


def blend_rotations(
    rotations: ArrayLike, weights: ArrayLike, *, return_iterations: bool = False
) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Weighted Karcher means of rotations.

    Args:
        rotations: ``(..., N, J, 4)`` unit quaternions (w, x, y, z): ``N`` inputs of ``J``
            rotations each, over any leading (frame) axes. Signs do not matter.
        weights: ``(N,)`` or ``(..., N)`` non-negative weights (normalised here).
        return_iterations: also return the ``(..., J)`` iterations each mean took.

    Returns:
        ``(..., J, 4)`` canonical (``w >= 0``) means ``m`` with
        ``sum_i w_i log(m^-1 q_i) = 0`` (to about 1e-13 rad), found by Gauss-Newton steps in
        the tangent space from the normalised hemisphere-aligned weighted sum. The mean is
        unique while the inputs lie within a half-turn of each other.
    """
    q = np.asarray(rotations, dtype=np.float64)
    if q.ndim < 3 or q.shape[-1] != 4:
        raise MotionError(f"blend_rotations: rotations must be (..., N, J, 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise MotionError("blend_rotations: rotations must be finite")
    lead, nn, nj = q.shape[:-3], q.shape[-3], q.shape[-2]
    w = check_weights(weights, nn)
    w = np.broadcast_to(w, (*lead, nn)) if w.ndim <= len(lead) + 1 else None
    if w is None:
        raise MotionError(f"blend_rotations: weights must be (N,) or (..., N), got {w!r}")
    norms = np.sqrt(np.einsum("...i,...i->...", q, q))
    if np.any(norms < 1e-12):
        raise MotionError("blend_rotations: rotations contain a zero quaternion")
    q = q / norms[..., None]
    b = int(np.prod(lead, dtype=np.int64))
    qb = np.ascontiguousarray(q.reshape(b, nn, nj, 4))
    wb = np.ascontiguousarray(w.reshape(b, nn))
    out = np.empty((b, nj, 4))
    steps = np.empty((b, nj), dtype=np.int64)
    _karcher_kernel(qb, wb, _KARCHER_TOL, _KARCHER_ITERS, out, steps)
    out = out.reshape(*lead, nj, 4)
    if return_iterations:
        return out, steps.reshape(*lead, nj)
    return out


def blend(postures: Sequence[Posture] | Sequence[Motion], weights: ArrayLike) -> Posture | Motion:
    """The weighted mean of several postures (or equal-length motions, frame by frame).

    Args:
        postures: ``N`` Postures, or ``N`` Motions with the same number of frames, on the same
            skeleton; or an array ``(..., N, J, 4)`` of rotations (then the result is
            :func:`blend_rotations`'s ``(..., J, 4)``).
        weights: ``(N,)`` non-negative weights, not all zero (normalised here); for motions
            also ``(F, N)``, one set per frame.

    Returns:
        A Posture (Motion with the first one's frame time): per joint, and for the root
        orientation, the weighted Karcher mean of the rotations (:func:`blend_rotations`);
        root position, translations and scales are weighted sums. Two postures give exactly
        :func:`interpolate`'s slerp.
    """
    if isinstance(postures, np.ndarray):
        return blend_rotations(postures, weights)
    items = list(postures)
    if not items:
        raise MotionError("blend: postures is empty")
    kinds = {isinstance(p, Motion) for p in items}
    if len(kinds) > 1 or not all(isinstance(p, (Motion, Posture)) for p in items):
        raise MotionError("blend: postures must be all Postures or all Motions")
    sk = _same_skeleton(items, "blend: postures")
    motion = kinds == {True}
    n = len(items)
    if motion:
        f = items[0].num_frames
        for i, m in enumerate(items):
            if m.num_frames != f:
                raise MotionError(
                    f"blend: postures[{i}] has {m.num_frames} frames, postures[0] has {f}"
                )
        w = check_weights(weights, n)
        if w.ndim == 1:
            w = np.broadcast_to(w, (f, n))
        elif w.shape != (f, n):
            raise MotionError(f"blend: weights must be ({n},) or ({f}, {n}), got {w.shape}")
        q = np.stack([m.rotations for m in items], axis=1)  # (F, N, J, 4)
        rot = blend_rotations(q, w)
        wc = w.T[..., None]  # (N, F, 1)
        root = np.einsum("nfk,nfi->fi", wc, np.stack([m.root_positions for m in items]))
        tr = _local_translations(items)
        trans = None if tr is None else np.einsum("nf,nfji->fji", w.T, np.stack(tr))
        sc = _scales(items, True)
        scales = None if sc is None else np.einsum("nf,nfji->fji", w.T, np.stack(sc))
        return Motion._from_owned(
            sk,
            np.ascontiguousarray(rot),
            root,
            items[0].frame_time,
            translations=trans,
            scales=scales,
            name="blend",
        )
    w = check_weights(weights, n)
    if w.ndim != 1:
        raise MotionError(f"blend: weights for postures must be ({n},), got {w.shape}")
    q = np.stack([p.rotations for p in items])[None]  # (1, N, J, 4)
    rot = blend_rotations(q, w)[0]
    root = w @ np.stack([p.root_position for p in items])
    tr = _local_translations(items)
    trans = None if tr is None else np.einsum("n,nji->ji", w, np.stack(tr))
    sc = _scales(items, False)
    scales = None if sc is None else np.einsum("n,nji->ji", w, np.stack(sc))
    return Posture(sk, rot, root, trans, scales)


# ------------------------------------------------------------------------------------------
# keyframes from mocap
# ------------------------------------------------------------------------------------------


def _curves(times, keys, ft, data, interpolation):
    """Sample key rotations/positions (taken at frames ``keys``) at every frame."""
    rot, root, trans, scales = data
    kt = keys * ft
    q = quat_unroll(rot[keys], axis=0)
    if interpolation in ("hermite", "squad"):
        m = catmull_rom_tangents(kt, q, quaternions=True)
        r = squad_arrays(kt, q, m, m, times)

        def vec(v):
            mv = catmull_rom_tangents(kt, v, quaternions=False)
            return hermite_arrays(kt, v, mv, mv, times)
    else:
        i0, i1, a = locate(kt, times)
        if interpolation == "step":
            idx = np.where(a >= 1.0, i1, i0)
            r = q[idx]
        else:
            r = quat_slerp(q[i0], q[i1], np.broadcast_to(a[:, None], q[i0].shape[:-1]))

        def vec(v):
            if interpolation == "step":
                return v[np.where(a >= 1.0, i1, i0)]
            ax = a.reshape(-1, *(1,) * (v.ndim - 1))
            return v[i0] + ax * (v[i1] - v[i0])

    return (
        r,
        vec(root[keys]),
        None if trans is None else vec(trans[keys]),
        None if scales is None else vec(scales[keys]),
    )


def reduce_keyframes(
    motion: Motion,
    tolerance: float,
    interpolation: str = "squad",
    *,
    max_keys: int | None = None,
) -> KeyframeMotion:
    """Keyframes for a motion: a :class:`~animkit.KeyframeMotion` with few keys whose joint
    positions, sampled at every frame time, stay within ``tolerance`` of the motion's.

    Greedy refinement: start with the first and last frame as keys; sample the curves at every
    frame, and in every key interval whose worst frame (the largest world joint position
    error) is off by more than ``tolerance``, make that frame a key; repeat. Keys are shared by
    all tracks and lie on frames.

    Args:
        motion: the motion.
        tolerance: largest allowed world joint position error, in the motion's length units
            (> 0).
        interpolation: ``"squad"``/``"hermite"`` (C1 curves), ``"linear"`` or ``"step"``.
        max_keys: stop refining at this many keys (the tolerance may then not be met).

    Returns:
        The keyframe motion (its name is the motion's). ``.to_motion(motion.fps)`` samples it
        back on the motion's frames.
    """
    if not isinstance(motion, Motion):
        raise MotionError(f"reduce_keyframes: motion must be a Motion, got {type(motion).__name__}")
    try:
        tol = float(tolerance)
    except (TypeError, ValueError):
        raise MotionError(
            f"reduce_keyframes: tolerance must be a number, got {tolerance!r}"
        ) from None
    if not np.isfinite(tol) or tol <= 0:
        raise MotionError(f"reduce_keyframes: tolerance must be positive, got {tolerance!r}")
    if interpolation not in ("squad", "hermite", "linear", "step"):
        raise MotionError(
            "reduce_keyframes: interpolation must be 'squad', 'hermite', 'linear' or 'step', "
            f"got {interpolation!r}"
        )
    f = motion.num_frames
    sk = motion.skeleton
    ft = motion.frame_time
    times = np.arange(f) * ft
    target = motion.joint_positions()
    data = (motion.rotations, motion.root_positions, motion.translations, motion.scales)
    keys = np.unique([0, max(f - 1, 0)])
    limit = f if max_keys is None else max(int(max_keys), keys.size)
    err = np.zeros(f)
    todo = np.arange(f)  # frames whose curves changed since the last pass
    while True:
        rot, root, trans, scales = _curves(times[todo], keys, ft, data, interpolation)
        pos = joint_positions_arrays(sk, rot, root, trans, scales)
        err[todo] = np.sqrt(np.max(np.sum((pos - target[todo]) ** 2, axis=-1), axis=-1))
        seg = np.searchsorted(keys, np.arange(f), side="right") - 1  # interval of each frame
        bad = err > tol
        bad[keys] = False
        if not bad.any() or keys.size >= limit:
            break
        order = np.lexsort((-err, seg))  # by interval, worst first
        first = np.ones(f, dtype=bool)
        first[1:] = seg[order][1:] != seg[order][:-1]
        worst = order[first]
        new = worst[bad[worst]]
        room = limit - keys.size
        if new.size > room:
            new = new[np.argsort(-err[new])[:room]]
        keys = np.union1d(keys, new)
        # a new key changes its own intervals and (through the tangents of its neighbours)
        # the intervals next to them
        at = np.searchsorted(keys, new)
        lo = keys[np.clip(at - 2, 0, keys.size - 1)]
        hi = keys[np.clip(at + 2, 0, keys.size - 1)]
        mark = np.zeros(f + 1, dtype=np.int64)
        np.add.at(mark, lo, 1)
        np.add.at(mark, hi + 1, -1)
        todo = np.nonzero(np.cumsum(mark[:f]) > 0)[0]
    kt = keys * ft
    return KeyframeMotion(
        sk,
        kt,
        motion.rotations[keys],
        motion.root_positions[keys],
        translations=None if motion.translations is None else motion.translations[keys],
        scales=None if motion.scales is None else motion.scales[keys],
        name=motion.name,
        interpolation=interpolation,
    )
