"""Motion interpolation: blending motions after aligning them in time, and blend spaces.

:func:`blend_motions` blends two or more motions (same skeleton) with weights:

1. **Time alignment.** Each motion gets key times ``K_i`` (the same number for all): events
   such as foot contacts (``align="keytimes"``; found with :mod:`animkit.contacts` when not
   given: alternating heel strikes), matched frames of a dynamic time warping of pose features
   against the first motion (``align="dtw"``), or only the start and a common end
   (``align="none"``: the same clock time in every motion). Between keys each motion's time
   maps piecewise-linearly to a shared normalised time. The blended key interval ``k`` lasts
   ``sum_i w_i (K_i[k+1] - K_i[k])``: the blended duration follows the weights.
2. **Root alignment.** Every motion's body (see :func:`animkit.body.body_root`) is expressed
   in its own ground frame (horizontal position and facing, :mod:`animkit.trajectory`);
   those local poses are blended (rotations by the Karcher mean of
   :func:`animkit.interpolation.blend_rotations`, positions linearly). The ground frame moves
   by the weighted sum of the motions' per-frame steps and turns, each measured in its own
   ground frame, integrated from where ``motions[0]`` starts. So motions that start anywhere,
   facing anywhere, blend, and a blend of cyclic walk cycles is a cycle again: played by an
   :class:`~animkit.Action` with root motion it continues cycle after cycle without a jump.

:class:`BlendSpace` places example motions at parameter points (1D or 2D, e.g. speed and turn
rate, measured by :func:`measure_parameters` when not given) and turns a parameter point into
weights by gradient-band interpolation (Unity's freeform Cartesian blend trees; Johansen
2009), Delaunay barycentric coordinates (Unreal's blend spaces), or radial basis functions
(Rose, Cohen and Bodenheimer 1998, "Verbs and Adverbs").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .body import body_root
from .clip import PoseArrays
from .contacts import contact_events, find_feet
from .errors import MotionError
from .interpolation import blend_rotations, check_weights
from .kinematics import forward_kinematics_arrays
from .motion import Motion, Posture
from .rotations import matrix_to_quat, quat_apply, quat_conjugate, quat_mul
from .skeleton import side_of
from .trajectory import facing_angles, forward_axis, ground_frames, root_trajectory, yaw_quaternions

__all__ = [
    "BlendSpace",
    "align_key_times",
    "blend_motions",
    "dtw_key_times",
    "dtw_path",
    "gait_key_times",
    "heel_strikes",
    "measure_parameters",
]

Align = Literal["keytimes", "dtw", "none"]
_UP = 1


# ------------------------------------------------------------------------------------------
# inputs
# ------------------------------------------------------------------------------------------


def _motions(motions: Sequence[Any], what: str = "motions") -> list[Motion]:
    out = []
    items = list(motions)
    if not items:
        raise MotionError(f"{what} is empty")
    for i, m in enumerate(items):
        if isinstance(m, Motion):
            out.append(m)
        elif hasattr(m, "to_motion"):
            out.append(m.to_motion(30.0))
        else:
            raise MotionError(f"{what}[{i}] is not a motion ({type(m).__name__})")
        if out[-1].num_frames < 2:
            raise MotionError(f"{what}[{i}] has fewer than two frames")
    sk = out[0].skeleton
    for i, m in enumerate(out[1:], start=1):
        if m.skeleton is not sk and not sk.same_topology(m.skeleton):
            raise MotionError(
                f"{what}[{i}] ({m.name or 'unnamed'}) is on a different skeleton than "
                f"{what}[0] ({out[0].name or 'unnamed'}): joint names or parents differ"
            )
    return out


def _check_key_times(key_times: Sequence[ArrayLike], motions: list[Motion]) -> list[NDArray]:
    if len(key_times) != len(motions):
        raise MotionError(
            f"key_times: expected one array per motion ({len(motions)}), got {len(key_times)}"
        )
    out = []
    for i, (k, m) in enumerate(zip(key_times, motions, strict=True)):
        a = np.asarray(k, dtype=np.float64)
        if a.ndim != 1 or a.size < 2:
            raise MotionError(f"key_times[{i}] must be a 1-D array of at least 2 times")
        if not np.all(np.isfinite(a)):
            raise MotionError(f"key_times[{i}] must be finite")
        if np.any(np.diff(a) <= 0):
            bad = int(np.argmax(np.diff(a) <= 0)) + 1
            raise MotionError(
                f"key_times[{i}] out of order: key {bad} ({a[bad]:g} s) is not after key "
                f"{bad - 1} ({a[bad - 1]:g} s)"
            )
        if a[0] < -1e-9 or a[-1] > m.duration + 1e-9:
            raise MotionError(
                f"key_times[{i}] must lie within the motion's 0..{m.duration:g} s, got "
                f"{a[0]:g}..{a[-1]:g}"
            )
        out.append(a)
    if len({a.size for a in out}) > 1:
        raise MotionError(
            f"key_times: every motion needs the same number of keys, got {[a.size for a in out]}"
        )
    return out


# ------------------------------------------------------------------------------------------
# time alignment
# ------------------------------------------------------------------------------------------


def heel_strikes(m: Motion) -> list[tuple[float, str]]:
    """``(time, side)`` of the heel-down events of the feet, in time order: time in seconds,
    side ``"l"`` or ``"r"`` (the foot/ankle joint of each side, else any foot joint: then the
    joint index as a string)."""
    feet = find_feet(m.skeleton, m)
    names = m.skeleton.names
    heels = [j for j in feet if "toe" not in names[j].lower() and side_of(names[j]) in ("l", "r")]
    if not heels:
        heels = feet
    out = []
    for e in contact_events(m, feet=heels):
        if e.kind == "down":
            out.append((e.time, side_of(names[e.joint]) or str(e.joint)))
    return out


def gait_key_times(motions: Sequence[Motion]) -> list[NDArray[np.float64]]:
    """Key times from foot contacts: the heel strikes of each motion, matched in order.

    Each motion's heel-down events (:func:`animkit.contacts.contact_events`) are taken from
    the first strike of the side that strikes first in ``motions[0]``; strikes of the same
    side repeating in a row keep the first. All motions keep the same number of keys (the
    smallest count), so the blend spans the steps they all have.

    Returns:
        One ``(K,)`` array of times (seconds) per motion, ``K >= 2``.
    """
    ms = _motions(motions)
    strikes = []
    for i, m in enumerate(ms):
        s = heel_strikes(m)
        alt = []
        for t, side in s:
            if not alt or alt[-1][1] != side:
                alt.append((t, side))
        if len(alt) < 2:
            raise MotionError(
                f"motions[{i}] ({m.name or 'unnamed'}): fewer than two foot contacts found; "
                "give key_times or use align='dtw'"
            )
        strikes.append(alt)
    first = strikes[0][0][1]
    keys = []
    for i, alt in enumerate(strikes):
        k = next((n for n, (_, side) in enumerate(alt) if side == first), None)
        if k is None:
            raise MotionError(f"motions[{i}]: no heel strike of side {first!r}")
        keys.append(np.array([t for t, _ in alt[k:]]))
    n = min(k.size for k in keys)
    if n < 2:
        raise MotionError(
            "the motions share fewer than two matching foot contacts; give key_times or use "
            "align='dtw'"
        )
    return [k[:n] for k in keys]


def _features(m: Motion) -> NDArray[np.float64]:
    """Per-frame pose features: joint positions in the body's ground frame, and their
    velocities scaled by 0.1 s, in units of the body height."""
    sk = m.skeleton
    body = body_root(m)
    arr = PoseArrays(m.rotations, m.root_positions, m.translations, m.scales)
    g, h = ground_frames(sk, arr, body, forward_axis(m))
    pos = m.joint_positions()
    local = quat_apply(yaw_quaternions(-h)[:, None], pos - g[:, None])
    vel = np.gradient(local, m.frame_time, axis=0) * 0.1
    scale = max(sk.height(), 1e-12)
    return np.concatenate([local.reshape(len(m), -1), vel.reshape(len(m), -1)], axis=1) / scale


def dtw_path(a: ArrayLike, b: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Dynamic time warping of feature sequences ``a (n, d)`` and ``b (m, d)`` (squared
    Euclidean cost, steps (1,0), (0,1), (1,1), both ends matched).

    Returns:
        ``(i, j)`` index arrays of the optimal monotone path from ``(0, 0)`` to
        ``(n-1, m-1)``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n, m = len(a), len(b)
    cost = (np.sum(a * a, axis=1)[:, None] + np.sum(b * b, axis=1)[None] - 2.0 * (a @ b.T)).clip(
        min=0.0
    )
    d = np.full((n, m), np.inf)
    s = np.cumsum(cost[0])
    d[0] = s
    for i in range(1, n):
        up = d[i - 1]
        diag = np.concatenate([[np.inf], d[i - 1, :-1]])
        a_ = cost[i] + np.minimum(up, diag)  # arriving from the row above
        s = np.cumsum(cost[i])
        # then moves along the row: d[i, j] = min_k<=j (a_[k] + s[j] - s[k])
        d[i] = s + np.minimum.accumulate(a_ - s)
    i, j = n - 1, m - 1
    pi, pj = [i], [j]
    while i > 0 or j > 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            cands = (d[i - 1, j - 1], d[i - 1, j], d[i, j - 1])
            k = int(np.argmin(cands))
            if k == 0:
                i, j = i - 1, j - 1
            elif k == 1:
                i -= 1
            else:
                j -= 1
        pi.append(i)
        pj.append(j)
    return np.array(pi[::-1]), np.array(pj[::-1])


def dtw_key_times(
    motions: Sequence[Motion], *, reference: int = 0, spacing: float = 0.2
) -> list[NDArray[np.float64]]:
    """Key times from dynamic time warping of pose features (joint positions and velocities
    in the body's ground frame) of every motion against ``motions[reference]``.

    Keys are reference frames about ``spacing`` seconds apart with, in each other motion, the
    mean of the frames the warping path matches to them; keys where some motion would not
    move forward are dropped, so every motion's key times increase.
    """
    ms = _motions(motions)
    ref = ms[reference]
    fr = _features(ref)
    matched = []
    for i, m in enumerate(ms):
        if i == reference:
            matched.append(np.arange(len(ref), dtype=np.float64))
            continue
        pi, pj = dtw_path(fr, _features(m))
        sums = np.bincount(pi, weights=pj, minlength=len(ref))
        cnt = np.bincount(pi, minlength=len(ref))
        matched.append(sums / cnt)
    step = max(round(spacing / ref.frame_time), 1)
    cand = list(range(0, len(ref), step))
    if cand[-1] != len(ref) - 1:
        cand.append(len(ref) - 1)
    keep = [cand[0]]
    for c in cand[1:]:
        if all(mt[c] > mt[keep[-1]] for mt in matched):
            keep.append(c)
    if len(keep) < 2:
        raise MotionError("dtw alignment found no common progress between the motions")
    idx = np.array(keep)
    return [mt[idx] * m.frame_time for mt, m in zip(matched, ms, strict=True)]


def align_key_times(
    motions: Sequence[Motion],
    align: Align = "keytimes",
    key_times: Sequence[ArrayLike] | None = None,
) -> list[NDArray[np.float64]]:
    """The key times (one ``(K,)`` array per motion, seconds) that :func:`blend_motions`
    maps between: ``key_times`` when given (checked: same count, increasing, inside each
    motion), else :func:`gait_key_times` (``"keytimes"``), :func:`dtw_key_times` (``"dtw"``)
    or ``[0, shortest duration]`` for every motion (``"none"``)."""
    ms = _motions(motions)
    if align not in ("keytimes", "dtw", "none"):
        raise MotionError(f"align must be 'keytimes', 'dtw' or 'none', got {align!r}")
    if key_times is not None:
        if align != "keytimes":
            raise MotionError("key_times are only used with align='keytimes'")
        return _check_key_times(key_times, ms)
    if align == "keytimes":
        return gait_key_times(ms)
    if align == "dtw":
        return dtw_key_times(ms)
    d = min(m.duration for m in ms)
    return [np.array([0.0, d]) for _ in ms]


# ------------------------------------------------------------------------------------------
# blending
# ------------------------------------------------------------------------------------------


def _wrap(a: NDArray) -> NDArray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class _Local:
    """A motion sampled at given times, with its body in its ground frame."""

    def __init__(self, m: Motion, times: NDArray, body: int, fwd: NDArray) -> None:
        sk = m.skeleton
        arr = m.sample_arrays(times, "clamp")
        fr = forward_kinematics_arrays(sk, *arr)
        rb = fr.rotations[:, body]
        rb = rb / np.linalg.norm(rb, axis=-2, keepdims=True)
        g, h = ground_frames(sk, arr, body, fwd)
        yinv = yaw_quaternions(-h)
        self.arrays = arr
        self.g = g
        self.h = h
        self.lq = quat_mul(yinv, matrix_to_quat(rb))
        self.lp = quat_apply(yinv, fr.positions[:, body] - g)
        self.translations = m.local_translations() if m.translations is not None else None
        self.local_tr = arr.translations


def _compose(
    ms: list[Motion],
    w: NDArray,
    times: list[NDArray],
    frame_time: float,
    name: str,
    place: bool = True,
) -> Motion:
    """Blend motions sampled at ``times`` (one array per motion, same length)."""
    sk = ms[0].skeleton
    body = body_root(ms[0])
    use = [i for i in range(len(ms)) if w[i] > 0]
    wu = w[use] / w[use].sum()
    loc = [_Local(ms[i], times[i], body, forward_axis(ms[i])) for i in use]
    t = times[0].size
    rot_stack = np.stack([lc.arrays.rotations for lc in loc], axis=1)  # (T, N, J, 4)
    rot_stack = np.array(rot_stack)
    rot_stack[:, :, body] = np.stack([lc.lq for lc in loc], axis=1)
    rot = np.array(blend_rotations(rot_stack, wu))
    lp = np.einsum("n,nti->ti", wu, np.stack([lc.lp for lc in loc]))
    trans = None
    if any(lc.arrays.translations is not None for lc in loc):
        tr = [
            lc.arrays.translations
            if lc.arrays.translations is not None
            else np.broadcast_to(sk.offsets, (t, len(sk), 3))
            for lc in loc
        ]
        trans = np.einsum("n,ntji->tji", wu, np.stack(tr))
    scales = None
    if any(lc.arrays.scales is not None for lc in loc):
        sc = [
            lc.arrays.scales if lc.arrays.scales is not None else np.ones((t, len(sk), 3))
            for lc in loc
        ]
        scales = np.einsum("n,ntji->tji", wu, np.stack(sc))
    # the ground frame: weighted steps and turns, each in its own ground frame
    g = np.zeros((t, 3))
    h = np.zeros(t)
    if place:
        steps = np.zeros((max(t - 1, 0), 3))
        turns = np.zeros(max(t - 1, 0))
        for wi, lc in zip(wu, loc, strict=True):
            steps += wi * quat_apply(yaw_quaternions(-lc.h[:-1]), np.diff(lc.g, axis=0))
            turns += wi * _wrap(np.diff(lc.h))
        first = loc[0] if use[0] == 0 else _Local(ms[0], times[0][:1], body, forward_axis(ms[0]))
        h[0] = first.h[0]
        h[1:] = h[0] + np.cumsum(turns)
        g[0] = first.g[0]
        if t > 1:
            g[1:] = g[0] + np.cumsum(quat_apply(yaw_quaternions(h[:-1]), steps), axis=0)
    yq = yaw_quaternions(h)
    wq = quat_mul(yq, rot[:, body])
    wp = quat_apply(yq, lp) + g
    root = np.empty((t, 3))
    if body == 0:
        rot[:, 0] = wq
        root[:] = wp
    else:
        # the joints above the body are held at motions[0]'s first frame
        m0 = ms[0]
        chain = []
        j = sk.parents[body]
        while j >= 0:
            chain.append(j)
            j = sk.parents[j]
        rot[:, chain] = m0.rotations[0, chain]
        root[:] = m0.root_positions[0]
        if trans is not None:
            trans[:, chain] = m0.local_translations()[0, chain]
        fr0 = forward_kinematics_arrays(
            sk,
            m0.rotations[:1],
            m0.root_positions[:1],
            None if m0.translations is None else m0.translations[:1],
            None if m0.scales is None else m0.scales[:1],
        )
        pr = fr0.rotations[0, sk.parents[body]]
        pq = matrix_to_quat(pr / np.linalg.norm(pr, axis=-2, keepdims=True))
        pp = fr0.positions[0, sk.parents[body]]
        pinv = quat_conjugate(pq)
        rot[:, body] = quat_mul(pinv, wq)
        if trans is None:
            trans = np.array(np.broadcast_to(sk.offsets, (t, len(sk), 3)))
        trans[:, body] = quat_apply(pinv, wp - pp)
    rot /= np.linalg.norm(rot, axis=-1, keepdims=True)
    return Motion(sk, rot, root, frame_time, translations=trans, scales=scales, name=name)


def _blended_times(keys: list[NDArray], w: NDArray, frame_time: float):
    """Frame times of the blend and, per motion, the times they map to."""
    seg = np.stack([np.diff(k) for k in keys])  # (N, K-1)
    kb = np.concatenate([[0.0], np.cumsum(w @ seg)])
    n = int(np.floor(kb[-1] / frame_time + 0.5)) + 1
    tb = np.minimum(np.arange(max(n, 2)) * frame_time, kb[-1])
    if n >= 2:
        tb[-1] = kb[-1]
    return tb, [np.interp(tb, kb, k) for k in keys]


def blend_motions(
    motions: Sequence[Motion],
    weights: ArrayLike,
    *,
    align: Align = "keytimes",
    key_times: Sequence[ArrayLike] | None = None,
    fps: float | None = None,
    name: str | None = None,
) -> Motion:
    """Blend motions after aligning them in time and on the ground (see the module doc).

    Args:
        motions: two or more (one is allowed) motions on the same skeleton; keyframe motions
            are sampled at 30 fps.
        weights: ``(N,)`` non-negative weights, not all zero (normalised here).
        align: ``"keytimes"`` (key times given, or heel strikes found by
            :func:`gait_key_times`), ``"dtw"`` (:func:`dtw_key_times`) or ``"none"``.
        key_times: one ``(K,)`` increasing array of times (seconds) per motion, the same
            ``K`` for all (e.g. contact events; five per walk cycle in the course): between
            them time maps piecewise-linearly.
        fps: frame rate of the result (default: that of ``motions[0]``).
        name: the result's name (default ``"blend"``).

    Returns:
        The blended :class:`~animkit.Motion`, from the first key to the last; its duration is
        the weighted mean of the motions' spans between their first and last keys.
    """
    ms = _motions(motions)
    w = check_weights(weights, len(ms))
    if w.ndim != 1:
        raise MotionError(f"weights must be ({len(ms)},), got {w.shape}")
    keys = align_key_times(ms, align, key_times)
    ft = ms[0].frame_time if fps is None else 1.0 / float(fps)
    if not np.isfinite(ft) or ft <= 0:
        raise MotionError(f"fps must be positive, got {fps!r}")
    _, times = _blended_times(keys, w, ft)
    return _compose(ms, w, times, ft, "blend" if name is None else name)


# ------------------------------------------------------------------------------------------
# blend spaces
# ------------------------------------------------------------------------------------------


def measure_parameters(motion: Motion) -> NDArray[np.float64]:
    """``(2,)`` (mean speed, turn rate) of a motion: the length of the body's ground path
    over the duration (units/s) and the net change of facing over the duration (rad/s,
    positive turning from +Z towards +X, i.e. counter-clockwise seen from above)."""
    m = _motions([motion])[0]
    path = root_trajectory(m)
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=-1)))
    a = facing_angles(m)
    d = m.duration
    return np.array([length / d, float(a[-1] - a[0]) / d])


class BlendSpace:
    """Example motions at parameter points; a parameter point gives blend weights.

    Args:
        motions: ``N`` example motions on one skeleton.
        parameters: ``(N,)`` or ``(N, 1)`` (1D) or ``(N, 2)`` (2D) parameter values; default
            :func:`measure_parameters` of each motion (mean speed, turn rate).
        method: ``"gradient_band"`` (Johansen's gradient band interpolation, as Unity's
            freeform Cartesian blend trees), ``"barycentric"`` (Delaunay triangles in 2D,
            neighbouring examples in 1D, as Unreal's blend spaces; points outside the examples'
            hull use the nearest point of the hull) or ``"rbf"`` (linear plus Gaussian radial
            basis functions, Rose et al. 1998; negative weights clipped, then normalised).
        align, key_times: the time alignment of :func:`blend_motions`, computed once for all
            examples.

    Distances are measured after scaling each parameter axis by the examples' range, so speed
    (units/s) and turn rate (rad/s) count alike. :meth:`weights` is non-negative, sums to 1,
    and is exactly one-hot at the examples.
    """

    def __init__(
        self,
        motions: Sequence[Motion],
        parameters: ArrayLike | None = None,
        method: Literal["gradient_band", "barycentric", "rbf"] = "gradient_band",
        *,
        align: Align = "keytimes",
        key_times: Sequence[ArrayLike] | None = None,
    ) -> None:
        self._motions = _motions(motions)
        n = len(self._motions)
        if n < 2:
            raise MotionError("motions: a blend space needs at least two examples")
        if method not in ("gradient_band", "barycentric", "rbf"):
            raise MotionError(
                f"method must be 'gradient_band', 'barycentric' or 'rbf', got {method!r}"
            )
        if parameters is None:
            p = np.stack([measure_parameters(m) for m in self._motions])
        else:
            p = np.asarray(parameters, dtype=np.float64)
            if p.ndim == 1:
                p = p[:, None]
            if p.ndim != 2 or p.shape[0] != n or p.shape[1] not in (1, 2):
                raise MotionError(
                    f"parameters must be ({n},), ({n}, 1) or ({n}, 2), got {np.shape(parameters)}"
                )
            if not np.all(np.isfinite(p)):
                raise MotionError("parameters must be finite")
        span = p.max(axis=0) - p.min(axis=0)
        self._scale = np.where(span > 1e-12, span, 1.0)
        self._points = p
        self._u = p / self._scale  # normalised examples
        diff = self._u[:, None] - self._u[None]
        d2 = np.sum(diff * diff, axis=-1)
        np.fill_diagonal(d2, np.inf)
        if np.any(d2 < 1e-18):
            i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
            raise MotionError(
                f"parameters: examples {min(i, j)} and {max(i, j)} are at the same point "
                f"{p[i].tolist()} (coincident examples)"
            )
        self.method = method
        self._setup()
        self._align = align
        self._keys = align_key_times(self._motions, align, key_times)

    # -- weights --------------------------------------------------------------------------

    def _setup(self) -> None:
        u = self._u
        n, dim = u.shape
        if self.method == "gradient_band":
            d = u[None, :, :] - u[:, None, :]  # d[i, j] = u_j - u_i
            l2 = np.sum(d * d, axis=-1)
            np.fill_diagonal(l2, 1.0)
            self._gb = (d / l2[..., None], np.einsum("ijk,ik->ij", d / l2[..., None], u))
        elif self.method == "barycentric":
            if dim == 1:
                self._order = np.argsort(u[:, 0])
            else:
                from scipy.spatial import Delaunay, QhullError

                try:
                    tri = Delaunay(u)
                except QhullError:
                    raise MotionError(
                        "parameters: the 2D examples are collinear (no triangles); use 1D "
                        "parameters"
                    ) from None
                self._tri = tri
                self._tf = tri.transform  # (S, 3, 2)
                hull = tri.convex_hull  # (E, 2) edges
                self._edges = u[hull]  # (E, 2, 2)
        else:
            diff = u[:, None] - u[None]
            dist = np.sqrt(np.sum(diff * diff, axis=-1))
            nn = np.where(np.eye(n, dtype=bool), np.inf, dist).min(axis=1)
            self._sigma = float(np.mean(nn))
            phi = np.exp(-((dist / self._sigma) ** 2))
            a = np.concatenate([np.ones((n, 1)), u], axis=1)  # linear part
            # fit the linear part by least squares, the RBFs to the rest (Rose et al.)
            lin, *_ = np.linalg.lstsq(a, np.eye(n), rcond=None)  # (dim+1, n)
            resid = np.eye(n) - a @ lin
            self._lin = lin
            self._rbf = np.linalg.solve(phi, resid)  # (n, n): rows: kernels, cols: examples

    def weights(self, p: ArrayLike) -> NDArray[np.float64]:
        """``(N,)`` blend weights at parameter point ``p`` (``(D,)`` or a scalar in 1D):
        non-negative, summing to 1, one-hot at an example's point."""
        q = np.asarray(p, dtype=np.float64).reshape(-1)
        if q.shape[0] != self._u.shape[1] or not np.all(np.isfinite(q)):
            raise MotionError(
                f"p must be {self._u.shape[1]} finite parameter value(s), got {np.asarray(p)!r}"
            )
        x = q / self._scale
        d2 = np.sum((self._u - x) ** 2, axis=1)
        hit = int(np.argmin(d2))
        if d2[hit] < 1e-24:  # at an example: exactly its weight (no rounding residue)
            w = np.zeros(len(d2))
            w[hit] = 1.0
            return w
        if self.method == "gradient_band":
            dn, off = self._gb
            h = 1.0 - (dn @ x - off)  # h[i, j] = 1 - (x - u_i).(u_j - u_i) / |u_j - u_i|^2
            np.fill_diagonal(h, np.inf)
            w = np.clip(h.min(axis=1), 0.0, 1.0)
        elif self.method == "barycentric":
            w = self._barycentric(x)
        else:
            d = self._u - x
            k = np.exp(-(np.sum(d * d, axis=1) / self._sigma**2))
            w = k @ self._rbf + np.concatenate([[1.0], x]) @ self._lin
            w = np.clip(w, 0.0, None)
            if w.sum() <= 1e-12:  # far outside: the nearest example
                w = np.zeros(len(w))
                w[int(np.argmin(np.sum(d * d, axis=1)))] = 1.0
        s = w.sum()
        if s <= 0:
            w = np.zeros(len(w))
            w[int(np.argmin(np.sum((self._u - x) ** 2, axis=1)))] = 1.0
            return w
        return w / s

    def _barycentric(self, x: NDArray) -> NDArray:
        n = self._u.shape[0]
        w = np.zeros(n)
        if self._u.shape[1] == 1:
            o = self._order
            v = self._u[o, 0]
            xv = min(max(x[0], v[0]), v[-1])
            i = int(np.clip(np.searchsorted(v, xv, side="right") - 1, 0, n - 2))
            a = (xv - v[i]) / (v[i + 1] - v[i])
            w[o[i]] = 1.0 - a
            w[o[i + 1]] += a
            return w
        tf = self._tf
        b2 = np.einsum("sij,sj->si", tf[:, :2], x - tf[:, 2])
        bary = np.concatenate([b2, 1.0 - b2.sum(axis=1, keepdims=True)], axis=1)
        inside = np.all(bary >= -1e-12, axis=1)
        if not inside.any():  # outside the hull: the nearest point of it
            e = self._edges
            ab = e[:, 1] - e[:, 0]
            t = np.clip(np.einsum("ei,ei->e", x - e[:, 0], ab) / np.sum(ab * ab, axis=1), 0, 1)
            pts = e[:, 0] + t[:, None] * ab
            x = pts[int(np.argmin(np.sum((pts - x) ** 2, axis=1)))]
            b2 = np.einsum("sij,sj->si", tf[:, :2], x - tf[:, 2])
            bary = np.concatenate([b2, 1.0 - b2.sum(axis=1, keepdims=True)], axis=1)
            inside = np.all(bary >= -1e-9, axis=1)
            if not inside.any():
                inside = bary.min(axis=1) == bary.min(axis=1).max()
        s = int(np.argmax(inside))
        np.add.at(w, self._tri.simplices[s], np.clip(bary[s], 0.0, 1.0))
        return w

    # -- motions --------------------------------------------------------------------------

    @property
    def parameters(self) -> NDArray[np.float64]:
        """``(N, D)`` the examples' parameter points."""
        return self._points

    @property
    def motions(self) -> list[Motion]:
        return list(self._motions)

    @property
    def key_times(self) -> list[NDArray[np.float64]]:
        """The examples' key times used for time alignment (one array per motion)."""
        return list(self._keys)

    def motion(self, p: ArrayLike, *, fps: float | None = None) -> Motion:
        """The blended motion at parameter point ``p`` (:func:`blend_motions` with
        :meth:`weights` and the examples' alignment)."""
        w = self.weights(p)
        ft = self._motions[0].frame_time if fps is None else 1.0 / float(fps)
        _, times = _blended_times(self._keys, w, ft)
        return _compose(self._motions, w, times, ft, f"blend space at {np.ravel(p).tolist()}")

    def duration(self, p: ArrayLike) -> float:
        """Seconds from the first to the last key of the blend at ``p``."""
        w = self.weights(p)
        seg = np.stack([np.diff(k) for k in self._keys])
        return float(np.sum(w @ seg))

    def sample(self, p: ArrayLike, t: float) -> Posture:
        """The blended posture at parameter point ``p`` and time ``t`` seconds of the blend
        (clamped to ``[0, duration(p)]``), in the blend's ground frame: the body above the
        origin facing +Z (use :meth:`motion` for the travelled trajectory)."""
        w = self.weights(p)
        seg = np.stack([np.diff(k) for k in self._keys])
        kb = np.concatenate([[0.0], np.cumsum(w @ seg)])
        tt = np.clip(float(t), 0.0, kb[-1])
        times = [np.array([np.interp(tt, kb, k)]) for k in self._keys]
        m = _compose(self._motions, w, times, 1.0, "sample", place=False)
        return m.posture(0)

    def plot_weights(self, path: str | Path, *, resolution: int = 80) -> Path:
        """Write a PNG of each example's weight over the parameter plane (2D: one image per
        example, the examples marked; 1D: one curve per example). Needs matplotlib (the
        ``viewer`` extra)."""
        try:
            import matplotlib

            matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise MotionError(
                "plot_weights needs matplotlib: pip install 'animkit[viewer]'"
            ) from exc
        path = Path(path)
        p = self._points
        lo, hi = p.min(axis=0), p.max(axis=0)
        pad = 0.15 * np.where(hi > lo, hi - lo, 1.0)
        lo, hi = lo - pad, hi + pad
        n = len(p)
        names = [m.name or f"#{i}" for i, m in enumerate(self._motions)]
        if p.shape[1] == 1:
            xs = np.linspace(lo[0], hi[0], resolution * 4)
            ws = np.stack([self.weights([x]) for x in xs])
            fig, ax = plt.subplots(figsize=(7, 3.5))
            for i in range(n):
                ax.plot(xs, ws[:, i], label=names[i])
            ax.plot(p[:, 0], np.ones(n), "k.", ms=8)
            ax.set_xlabel("parameter")
            ax.set_ylabel("weight")
            ax.set_title(f"blend space weights ({self.method})")
            ax.legend(fontsize=7)
        else:
            xs = np.linspace(lo[0], hi[0], resolution)
            ys = np.linspace(lo[1], hi[1], resolution)
            grid = np.array([[self.weights([x, y]) for x in xs] for y in ys])  # (Y, X, N)
            cols = min(n, 4)
            rows = -(-n // cols)
            fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
            for i in range(rows * cols):
                ax = axes[i // cols][i % cols]
                if i >= n:
                    ax.axis("off")
                    continue
                im = ax.imshow(
                    grid[..., i],
                    origin="lower",
                    extent=(lo[0], hi[0], lo[1], hi[1]),
                    aspect="auto",
                    vmin=0,
                    vmax=1,
                    cmap="viridis",
                )
                ax.plot(p[:, 0], p[:, 1], "w.", ms=6)
                ax.plot(p[i, 0], p[i, 1], "r*", ms=10)
                ax.set_title(names[i], fontsize=8)
                ax.tick_params(labelsize=6)
            fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8)
            fig.suptitle(f"blend space weights ({self.method})")
        fig.savefig(path, dpi=90)
        plt.close(fig)
        return path

    def __repr__(self) -> str:
        return (
            f"<BlendSpace: {len(self._motions)} examples, {self._points.shape[1]}D, {self.method}>"
        )
