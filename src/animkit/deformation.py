"""Motion deformation: motion warping, time warping and foot-skate cleanup.

* :func:`warp` (motion warping, Witkin and Popovic 1995, in the course's form): a key posture
  at a key time, blended in and out over given durations. Inside the window
  ``[key - blend_in, key + blend_out]`` a smooth weight ``w`` ramps 0 -> 1 -> 0 (a smoothstep
  on each side, :func:`warp_weights`); every joint's local rotation ``R`` becomes
  ``slerp(R, (dest src^-1) R, w)`` (``src`` the motion's posture at the key time, ``dest`` the
  key posture), the root orientation likewise, and the root position (and any local
  translations or scales) ``org + w (dest - src)``. Outside the window frames are unchanged,
  bit for bit. :func:`warp_ik` makes the key posture by IK.
* :func:`time_warp`: retiming through a monotone curve (source time per output frame, a
  callable, or monotone PCHIP through knots).
* :func:`cleanup_foot_skate` (Kovar, Schreiner and Gleicher 2002): one pinned position per
  foot contact, analytic two-bone legs over all frames at once, the pelvis lowered where the
  legs cannot reach, corrections blended in and out of contact; :func:`foot_skate_report`
  gives the before/after figures.

Every function takes and returns :class:`~animkit.Motion` (times in seconds from frame 0);
arrays are processed over all frames at once.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import finite_number as _number
from .errors import MotionError
from .motion import Motion, Posture
from .rotations import (
    quat_apply,
    quat_between,
    quat_conjugate,
    quat_from_rotvec,
    quat_mul,
    quat_to_rotvec,
)

__all__ = [
    "FootSkateReport",
    "cleanup_foot_skate",
    "foot_skate_report",
    "smoothstep",
    "time_warp",
    "warp",
    "warp_ik",
    "warp_weights",
]

#: slack (seconds) when checking times against a motion's range, for frame times written in
#: files to a few digits
_TIME_TOL = 1e-9

#: most output frames :func:`time_warp` makes from a duration or knots (over 9 hours at 30
#: fps; about 1 GB of rotations for a 30-joint skeleton)
MAX_OUTPUT_FRAMES = 1_000_000


def _output_times(length: float, dt: float, what: str) -> NDArray[np.float64]:
    """Output frame times ``0, dt, ...`` up to ``length`` seconds, at most
    :data:`MAX_OUTPUT_FRAMES` of them."""
    n = float(np.floor(length / dt + 1e-9)) + 1
    if not n <= MAX_OUTPUT_FRAMES:
        raise MotionError(
            f"{what} = {length:g} s would make {n:.4g} output frames at {1 / dt:g} fps, more "
            f"than the {MAX_OUTPUT_FRAMES} allowed"
        )
    return np.arange(int(n)) * dt


# ------------------------------------------------------------------------------------------
# checks
# ------------------------------------------------------------------------------------------


def _check_motion(motion: Any, what: str = "motion") -> Motion:
    if not isinstance(motion, Motion):
        if hasattr(motion, "to_motion"):
            raise MotionError(
                f"{what}: expected an animkit.Motion, got {type(motion).__name__} (sample it "
                "first with .to_motion(fps))"
            )
        raise MotionError(f"{what}: expected an animkit.Motion, got {type(motion).__name__}")
    if motion.num_frames == 0:
        raise MotionError(f"{what}: the motion has no frames")
    return motion


def _per_key(value: Any, n: int, what: str) -> list[float]:
    """A scalar or one value per key, as finite non-negative floats."""
    if np.ndim(value) == 0:
        vals = [value] * n
    else:
        vals = list(np.asarray(value, dtype=object).ravel())
        if len(vals) != n:
            raise MotionError(
                f"{what}: expected a scalar or one value per key ({n}), got {len(vals)}"
            )
    out = []
    for i, v in enumerate(vals):
        f = _number(v, what if n == 1 else f"{what}[{i}]")
        if f < 0:
            raise MotionError(f"{what} must not be negative, got {f}")
        out.append(f)
    return out


# ------------------------------------------------------------------------------------------
# weights
# ------------------------------------------------------------------------------------------


def smoothstep(s: ArrayLike) -> NDArray[np.float64]:
    """``3 s^2 - 2 s^3`` for ``s`` clipped to ``[0, 1]``: 0 and 1 at the ends with zero slope
    there (C1), the ramp used on each side of a warp window."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def warp_weights(
    times: ArrayLike, key_time: float, blend_in: float, blend_out: float
) -> NDArray[np.float64]:
    """The warp weight at ``times`` (seconds, any shape): 0 outside ``[key_time - blend_in,
    key_time + blend_out]``, 1 at the key time, a smoothstep on each side (C1 everywhere).
    A zero ``blend_in`` (``blend_out``) gives a hard edge: weight 1 from the key time on (up to
    it)."""
    t = np.asarray(times, dtype=np.float64)
    k = float(key_time)
    bi, bo = float(blend_in), float(blend_out)
    w = np.zeros(t.shape)
    before = (t <= k) & (t >= k - bi)
    after = (t >= k) & (t <= k + bo)
    if bi > 0:
        w = np.where(before, smoothstep((t - (k - bi)) / bi), w)
    if bo > 0:
        w = np.where(after, np.maximum(w, smoothstep(((k + bo) - t) / bo)), w)
    w = np.where(t == k, 1.0, w)
    return w


# ------------------------------------------------------------------------------------------
# motion warping
# ------------------------------------------------------------------------------------------


def _key_arrays(motion: Motion, posture: Any, what: str):
    """(rotations (J, 4), root (3,), local translations (J, 3) or None, scales or None)."""
    if not isinstance(posture, Posture):
        raise MotionError(f"{what}: expected an animkit.Posture, got {type(posture).__name__}")
    sk, other = motion.skeleton, posture.skeleton
    if other is not sk and not sk.same_topology(other):
        raise MotionError(
            f"{what} is on another skeleton ({other.name or 'unnamed'}, {len(other)} joints) "
            f"than the motion ({sk.name or 'unnamed'}, {len(sk)} joints)"
        )
    rot = np.asarray(posture.rotations, dtype=np.float64)
    root = np.asarray(posture.root_position, dtype=np.float64)
    if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(root))):
        raise MotionError(f"{what}: the key posture has non-finite values")
    return rot, root


def warp(
    motion: Motion,
    key_time: float | Sequence[float],
    key_posture: Posture | Sequence[Posture],
    *,
    blend_in: float | Sequence[float],
    blend_out: float | Sequence[float],
) -> Motion:
    """Motion warping: deform ``motion`` towards a key posture at a key time.

    Args:
        motion: the motion (times in seconds from frame 0).
        key_time: the key time (seconds), within the motion; or a sequence of them.
        key_posture: the posture the motion takes at the key time (same skeleton); or one per
            key time.
        blend_in: seconds before the key over which the deformation ramps in (>= 0); a scalar or
            one per key.
        blend_out: seconds after the key over which it ramps out (>= 0); a scalar or one per
            key. The window ``[key - blend_in, key + blend_out]`` must lie within the motion.

    Returns:
        A new :class:`~animkit.Motion` (same frame time, name and translations). With the
        weight ``w`` of :func:`warp_weights` at each frame, per joint ``R -> D^w R`` with
        ``D = dest src^-1`` on the shortest arc, which is exactly ``slerp(R, D R, w)``; the root
        position ``p -> p + w (dest - src)``, local translations and scales likewise. ``src`` is
        the motion sampled at the key time (slerp between the neighbouring frames when it falls
        between frames). Frames outside every window are the input's, bit for bit; on a frame
        at the key time the result is the key posture (to rounding).

    Several keys are applied one after the other, in the order given, each to the result of
    the previous ones: ``src`` of key ``i`` is the motion already warped by keys ``0 .. i-1``.
    So every key is met exactly at its key time unless the window of a *later* key covers it
    (then the later key's offset is added on top there); keep the windows of keys that must
    both hold exactly apart, or order the keys by importance, last wins.

    Example (the course's punch; the fist moved 0.2 m down with IK)::

        punch = builtin_motion("punch", 30)
        hand = punch.posture_at(0.8).joint_positions()[punch.skeleton.index("right_hand")]
        warped = warp_ik(punch, 0.8, {"right_hand": hand - [0, 0.2, 0]},
                         blend_in=0.7, blend_out=0.5)

    Raises:
        MotionError: NaN or out-of-range key times, negative or non-finite blend durations, a
            window reaching outside the motion, a key posture on another skeleton or with
            non-finite values, mismatched numbers of keys.
    """
    m = _check_motion(motion)
    if isinstance(key_posture, Posture):
        postures = [key_posture]
        if np.ndim(key_time) != 0:
            raise MotionError("key_time: one key posture needs one key time (a number)")
        times = [key_time]
    else:
        if isinstance(key_posture, (str, bytes)) or not isinstance(key_posture, Sequence):
            raise MotionError(
                "key_posture: expected an animkit.Posture or a sequence of them, got "
                f"{type(key_posture).__name__}"
            )
        postures = list(key_posture)
        if np.ndim(key_time) == 0:
            raise MotionError("key_time: several key postures need a sequence of key times")
        times = list(np.asarray(key_time, dtype=object).ravel())
        if len(times) != len(postures):
            raise MotionError(f"key_time: {len(times)} key times for {len(postures)} key postures")
    n = len(postures)
    if n == 0:
        return m.replace()
    keys = [_number(t, "key_time" if n == 1 else f"key_time[{i}]") for i, t in enumerate(times)]
    bins = _per_key(blend_in, n, "blend_in")
    bouts = _per_key(blend_out, n, "blend_out")
    end = m.duration
    for i, (k, bi, bo) in enumerate(zip(keys, bins, bouts, strict=True)):
        tag = "" if n == 1 else f"[{i}]"
        if not -_TIME_TOL <= k <= end + _TIME_TOL:
            raise MotionError(f"key_time{tag} = {k} s is outside the motion (0 to {end:g} s)")
        if k - bi < -_TIME_TOL or k + bo > end + _TIME_TOL:
            raise MotionError(
                f"warp window{tag} [{k - bi:g}, {k + bo:g}] s (key_time - blend_in, key_time + "
                f"blend_out) reaches outside the motion (0 to {end:g} s); shorten blend_in or "
                "blend_out"
            )
    dests = [
        _key_arrays(m, p, "key_posture" if n == 1 else f"key_posture[{i}]")
        for i, p in enumerate(postures)
    ]
    # translations/scales: warped too when the motion or a key posture has them
    has_tr = m.translations is not None or any(p.translations is not None for p in postures)
    has_sc = m.scales is not None or any(p.scales is not None for p in postures)
    rot = np.array(m.rotations)
    root = np.array(m.root_positions)
    j = len(m.skeleton)
    offsets = np.asarray(m.skeleton.offsets, dtype=np.float64)
    tr = sc = None
    if has_tr:
        tr = (
            np.array(m.translations)
            if m.translations is not None
            else np.tile(offsets, (m.num_frames, 1, 1))
        )
    if has_sc:
        sc = np.array(m.scales) if m.scales is not None else np.ones((m.num_frames, j, 3))
    t = m.times
    cur = m
    for i, (k, bi, bo) in enumerate(zip(keys, bins, bouts, strict=True)):
        w = warp_weights(t, k, bi, bo)
        nz = np.nonzero(w > 0)[0]
        if nz.size == 0:
            continue
        idx = slice(int(nz[0]), int(nz[-1]) + 1)  # the window is one run of frames
        wi = w[idx]
        src = cur.sample_arrays([k])
        drot, droot = dests[i]
        d = quat_mul(drot, quat_conjugate(src.rotations[0]))  # (J, 4)
        rv = quat_to_rotvec(d)  # shortest arc, angle in [0, pi]
        ang = np.linalg.norm(rv, axis=-1)
        axis = rv / np.where(ang > 0, ang, 1.0)[:, None]
        half = 0.5 * wi[:, None] * ang[None]  # D^w = (cos(w a / 2), sin(w a / 2) axis)
        dw = np.empty((wi.size, j, 4))
        dw[..., 0] = np.cos(half)
        dw[..., 1:] = np.sin(half)[..., None] * axis[None]
        rot[idx] = quat_mul(dw, rot[idx])
        root[idx] += wi[:, None] * (droot - src.root_positions[0])
        p = postures[i]
        if tr is not None:
            s_tr = src.translations[0] if src.translations is not None else offsets
            d_tr = np.asarray(p.translations) if p.translations is not None else offsets
            delta = d_tr - s_tr
            delta[0] = 0.0  # the root's slot: its position is the root position
            tr[idx] += wi[:, None, None] * delta[None]
        if sc is not None:
            s_sc = src.scales[0] if src.scales is not None else np.ones((j, 3))
            d_sc = np.asarray(p.scales) if p.scales is not None else np.ones((j, 3))
            sc[idx] += wi[:, None, None] * (d_sc - s_sc)[None]
        if i + 1 < n:
            cur = Motion._from_owned(
                m.skeleton,
                rot.copy(),
                root.copy(),
                m.frame_time,
                translations=None if tr is None else tr.copy(),
                scales=None if sc is None else sc.copy(),
            )
    return Motion._from_owned(
        m.skeleton, rot, root, m.frame_time, translations=tr, scales=sc, name=m.name
    )


def warp_ik(
    motion: Motion,
    key_time: float,
    targets: Mapping[str, ArrayLike],
    *,
    blend_in: float,
    blend_out: float,
    method: str = "dls",
    **ik_options: Any,
) -> Motion:
    """:func:`warp` with the key posture made by IK: ``animkit.ik.solve(motion.posture_at(
    key_time), targets, method=method, **ik_options)``.

    ``targets`` maps effector (joint, segment or end-site name) -> ``(3,)`` world position.
    The course's example, the punch with its fist moved 0.2 m down at the key::

        from animkit.data import builtin_motion
        from animkit.deformation import warp_ik
        punch = builtin_motion("punch", 30)
        key = punch.posture_at(0.8)
        hand = key.joint_positions()[punch.skeleton.index("right_hand")]
        low = warp_ik(punch, 0.8, {"right_hand": hand - [0.0, 0.2, 0.0]},
                      blend_in=0.7, blend_out=0.5)

    Raises:
        MotionError: as :func:`warp`; :class:`animkit.ik.IKError` for bad targets.
    """
    from .ik import solve

    m = _check_motion(motion)
    k = _number(key_time, "key_time")
    if not -_TIME_TOL <= k <= m.duration + _TIME_TOL:
        raise MotionError(f"key_time = {k} s is outside the motion (0 to {m.duration:g} s)")
    res = solve(m.posture_at(k), targets, method=method, **ik_options)
    return warp(m, k, res.posture, blend_in=blend_in, blend_out=blend_out)


# ------------------------------------------------------------------------------------------
# time warping
# ------------------------------------------------------------------------------------------


def time_warp(
    motion: Motion,
    times: ArrayLike | Callable[[Any], Any],
    *,
    duration: float | None = None,
) -> Motion:
    """Retime ``motion`` through a monotone curve; the frame rate is kept.

    Args:
        motion: the motion.
        times: one of
            * an ``(N,)`` array: the source time (seconds) of each output frame, non-decreasing
              and within the motion;
            * a callable ``t -> source t`` (output seconds to source seconds), evaluated at the
              output frame times ``0, dt, ...`` up to ``duration``; called with the array of
              times, or once per time when it does not take arrays;
            * a ``(K, 2)`` array of knots ``(output time, source time)``, output times
              increasing from 0, source times non-decreasing: interpolated by monotone cubic
              Hermite (``scipy.interpolate.PchipInterpolator``), which never overshoots, so
              the curve is monotone wherever the knots are. The output spans 0 to the last
              output knot.
        duration: output length in seconds for a callable (default: the motion's duration).
            A duration or last knot giving more than :data:`MAX_OUTPUT_FRAMES` output frames
            is refused.

    Returns:
        A :class:`~animkit.Motion` with the same frame time whose frame ``i`` is the motion
        sampled at the ``i``-th source time (:meth:`Motion.sample_arrays`: slerp between
        neighbouring frames, positions linear).

    Raises:
        MotionError: source times that decrease, are not finite or leave the motion; knots
            whose output times do not increase from 0; a callable that returns the wrong
            shape.
    """
    m = _check_motion(motion)
    dt = m.frame_time
    end = m.duration
    if callable(times):
        d = end if duration is None else _number(duration, "duration")
        if d < 0:
            raise MotionError(f"duration must not be negative, got {d}")
        out_t = _output_times(d, dt, "duration")
        try:
            src = np.asarray(times(out_t), dtype=np.float64)
            if src.shape != out_t.shape:
                raise ValueError
        except Exception:  # a scalar function: evaluate once per time
            try:
                src = np.array([float(times(float(x))) for x in out_t])
            except Exception as exc:
                raise MotionError(
                    f"times: the callable failed on output times ({type(exc).__name__}: {exc})"
                ) from None
        what = "times(t)"
    else:
        if duration is not None:
            raise MotionError("duration: only a callable `times` takes a duration")
        try:
            a = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError):
            raise MotionError(
                "times: expected an (N,) array of source times, a callable or (K, 2) knots"
            ) from None
        if a.ndim == 1:
            src = a
            what = "times"
        elif a.ndim == 2 and a.shape[1] == 2:
            src = _knot_times(a, dt)
            what = "times (knots)"
        else:
            raise MotionError(
                f"times: expected an (N,) array of source times or (K, 2) knots, got shape "
                f"{a.shape}"
            )
    if src.size == 0:
        raise MotionError(f"{what}: no output frames")
    if not np.all(np.isfinite(src)):
        raise MotionError(f"{what}: source times must be finite")
    if np.any(np.diff(src) < 0):
        i = int(np.argmax(np.diff(src) < 0))
        raise MotionError(
            f"{what}: source times must not decrease (a monotone time warp); output frame {i + 1} "
            f"goes back from {src[i]:g} s to {src[i + 1]:g} s"
        )
    if src[0] < -_TIME_TOL or src[-1] > end + _TIME_TOL:
        raise MotionError(
            f"{what}: source times {src[0]:g} to {src[-1]:g} s leave the motion (0 to {end:g} s)"
        )
    src = np.clip(src, 0.0, end)
    rot, root, tr, sc = m.sample_arrays(src)
    return Motion._from_owned(
        m.skeleton,
        np.ascontiguousarray(rot),
        np.ascontiguousarray(root),
        dt,
        translations=None if tr is None else np.ascontiguousarray(tr),
        scales=None if sc is None else np.ascontiguousarray(sc),
        name=m.name,
    )


def _knot_times(knots: NDArray, dt: float) -> NDArray[np.float64]:
    from scipy.interpolate import PchipInterpolator

    if knots.shape[0] < 2:
        raise MotionError("times (knots): need at least two (output time, source time) knots")
    if not np.all(np.isfinite(knots)):
        raise MotionError("times (knots): knots must be finite")
    to, ts = knots[:, 0], knots[:, 1]
    if abs(to[0]) > _TIME_TOL:
        raise MotionError(f"times (knots): the first output time must be 0, got {to[0]:g}")
    if np.any(np.diff(to) <= 0):
        raise MotionError("times (knots): output times must increase")
    if np.any(np.diff(ts) < 0):
        raise MotionError("times (knots): source times must not decrease (a monotone time warp)")
    out_t = _output_times(float(to[-1]), dt, "times (knots): the last output time")
    return np.asarray(PchipInterpolator(to, ts, extrapolate=False)(np.clip(out_t, 0, to[-1])))


# ------------------------------------------------------------------------------------------
# foot-skate cleanup
# ------------------------------------------------------------------------------------------

_UP = 1  # Y-up, as the rest of the library

#: weight of the foot's direction in a knee's pole, against the knee's own bend (whose length
#: is up to half a leg): it decides for legs bent less than about 6 degrees
POLE_BIAS = 0.05


def _unit(v: NDArray) -> NDArray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-300, n, 1.0)


def _signed_permutation(mat: NDArray) -> tuple[NDArray, NDArray]:
    """``(perm (3,), sign (3,))`` with ``mat @ v == sign * v[perm]`` for an axis-permuting
    rotation (every :func:`animkit.editing.up_axis_matrix`)."""
    perm = np.argmax(np.abs(mat), axis=1)
    return perm, mat[np.arange(3), perm]


def _change_axes(m: Motion, mat: NDArray, skeleton: Any = None) -> Motion:
    """``m`` in the axes turned by the axis-permuting rotation ``mat`` (3, 3), as
    :func:`animkit.editing.transform` does it but exactly: positions and the vector parts of
    the quaternions are only reordered and negated (``(w, v) -> (w, mat v)``), so turning back
    with ``mat.T`` restores every number bit for bit. ``skeleton`` (default
    ``m.skeleton.transformed(mat)``) is the result's skeleton."""
    perm, sign = _signed_permutation(mat)
    rot = np.array(m.rotations)
    rot[..., 1:] = m.rotations[..., 1 + perm] * sign
    tr = None if m.translations is None else m.translations[..., perm] * sign
    sc = None if m.scales is None else np.ascontiguousarray(m.scales[..., perm])
    return Motion._from_owned(
        m.skeleton.transformed(mat) if skeleton is None else skeleton,
        rot,
        np.ascontiguousarray(m.root_positions[..., perm] * sign),
        m.frame_time,
        translations=None if tr is None else np.ascontiguousarray(tr),
        scales=sc,
        name=m.name,
    )


def _up_matrix(m: Motion, what: str) -> NDArray | None:
    """The rotation taking ``m``'s up axis (:func:`animkit.up_axis.detect_up`) to +Y, or
    ``None`` for a Y-up motion or when the body does not say (then Y is trusted, with an
    :class:`~animkit.errors.AnimkitWarning` when head and feet were found but point along no
    single axis)."""
    import warnings

    from .editing import up_axis_matrix
    from .errors import AnimkitWarning
    from .up_axis import up_cues

    cues = up_cues(m)
    up = cues["up"]
    if up is None and cues["direction"] is not None:
        warnings.warn(
            f"{what}: the up axis is unclear (the feet-to-head direction "
            f"{np.round(cues['direction'], 2).tolist()} is along no single axis); treating "
            "the motion as Y-up",
            AnimkitWarning,
            stacklevel=3,
        )
    if up is None or up == "y":
        return None
    return up_axis_matrix(up)


def _contact_columns(m: Motion, contacts: Any, feet: Any) -> tuple[NDArray, NDArray]:
    """(feet joint indices (n,), contacts (F, n) booleans)."""
    from .contacts import find_feet, foot_contacts

    sk = m.skeleton
    if feet is None:
        idx = np.asarray(find_feet(sk, m), dtype=np.int64)
    else:
        try:
            idx = np.asarray([sk.index(f) for f in feet], dtype=np.int64)
        except Exception as exc:
            raise MotionError(f"feet: unknown joint ({exc})") from None
    if idx.size == 0:
        raise MotionError("feet: no foot joints given or found")
    if contacts is None:
        c = foot_contacts(m, idx)
    else:
        c = np.asarray(contacts)
        if c.shape != (m.num_frames, idx.size):
            raise MotionError(
                f"contacts must have shape ({m.num_frames}, {idx.size}) (frames, feet: "
                f"{', '.join(sk.names[i] for i in idx)}), got {c.shape}"
            )
        if c.dtype != bool:
            if c.dtype.kind not in "biuf" or not np.all(np.isin(c, (0, 1))):
                raise MotionError("contacts must be booleans (or 0/1) per frame and foot")
            c = c.astype(bool)
    return idx, c


def _legs(m: Motion, idx: NDArray) -> list[tuple[int, list[int]]]:
    """Per leg: (contact column of its ankle, contact columns of joints below the ankle). A
    column is an ankle when no other column is its ancestor."""
    par = m.skeleton.parents
    col = {int(j): k for k, j in enumerate(idx)}

    def ancestor_column(j: int) -> int | None:
        p = int(par[j])
        while p >= 0:
            if p in col:
                return col[p]
            p = int(par[p])
        return None

    legs: dict[int, list[int]] = {}
    for k, j in enumerate(idx):
        a = ancestor_column(int(j))
        if a is None:
            legs.setdefault(k, [])
        else:
            while ancestor_column(int(idx[a])) is not None:
                a = ancestor_column(int(idx[a]))
            legs.setdefault(a, []).append(k)
    for a in legs:
        j = int(idx[a])
        knee = int(par[j])
        if knee <= 0 or int(par[knee]) < 0:
            raise MotionError(
                f"feet: {m.skeleton.names[j]} has no two-bone leg (hip, knee) above it"
            )
    return sorted(legs.items())


def _runs(c: NDArray) -> list[tuple[int, int]]:
    """``[start, stop)`` frame ranges where ``c`` (F,) is True."""
    d = np.diff(np.concatenate([[0], c.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True))


def _pins(p: NDArray, c: NDArray) -> NDArray[np.float64]:
    """``(F, 3)`` pinned position per frame of one joint (NaN where free): per contact interval
    the median horizontal position, at the joint's ground height (the median height over all
    its contact frames)."""
    out = np.full(p.shape, np.nan)
    if not c.any():
        return out
    ground = float(np.median(p[c, _UP]))
    for a, b in _runs(c):
        pin = np.median(p[a:b], axis=0)
        pin[_UP] = ground
        out[a:b] = pin
    return out


def _spread(delta: NDArray, active: NDArray, frame_time: float, blend: float):
    """Blend a per-frame correction in and out of its constrained frames.

    ``delta`` (F, 3) is valid where ``active`` (F,); returns ``(delta (F, 3), weight (F,))``:
    outside the constrained frames the correction of the nearest one is held (between two
    constrained spans closer than two blend times it goes smoothly from one to the other) and
    the weight falls from 1 to 0 by a smoothstep over ``blend`` seconds."""
    f = active.shape[0]
    ar = np.arange(f)
    if not active.any():
        return np.zeros((f, 3)), np.zeros(f)
    prev = np.maximum.accumulate(np.where(active, ar, -1))
    nxt = np.minimum.accumulate(np.where(active, ar, f)[::-1])[::-1]
    has_p, has_n = prev >= 0, nxt < f
    dp = np.where(has_p, (ar - prev) * frame_time, np.inf)
    dn = np.where(has_n, (nxt - ar) * frame_time, np.inf)
    if blend > 0:
        w = np.maximum(smoothstep(1.0 - dp / blend), smoothstep(1.0 - dn / blend))
    else:
        w = np.zeros(f)
    w[active] = 1.0
    vp = delta[np.clip(prev, 0, f - 1)]
    vn = delta[np.clip(nxt, 0, f - 1)]
    both = has_p & has_n
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(both, dp / np.where(both, dp + dn, 1.0), np.where(has_p, 0.0, 1.0))
    s = smoothstep(s)[:, None]
    out = np.where(has_p[:, None], vp, 0.0) * (1 - s) + np.where(has_n[:, None], vn, 0.0) * s
    out[active] = delta[active]
    return out, w


def _project_hips(d, hips, lmax, targets, active, iterations: int) -> NDArray[np.float64]:
    """Alternating projections of the root shift ``d`` (F, 3) onto the balls of radius
    ``lmax`` around each active target (the hip must lie within reach of its foot)."""
    d = np.array(d)
    for _ in range(max(int(iterations), 1)):
        moved = False
        for h, lm, t, a in zip(hips, lmax, targets, active, strict=True):
            v = h + d - t
            n = np.linalg.norm(v, axis=-1)
            over = a & (n > lm * (1 + 1e-12))
            if over.any():
                moved = True
                d[over] -= ((n[over] - lm[over]) / n[over])[:, None] * v[over]
        if not moved:
            break
    return d


def cleanup_foot_skate(
    motion: Motion,
    contacts: ArrayLike | None = None,
    *,
    blend: float = 0.1,
    feet: Sequence[str | int] | None = None,
    reach: float = 0.98,
    iterations: int = 20,
) -> Motion:
    """Remove foot skating (Kovar, Schreiner and Gleicher 2002).

    Args:
        motion: the motion, in any up axis: :func:`animkit.up_axis.detect_up` decides (``None``,
            an unclear body, is taken as Y-up). A motion that is not Y-up (a MakeHuman Z-up
            export) is turned Y-up for the cleanup and turned back exactly (an axis
            permutation), so the result is in the input's own axes and on its skeleton.
        contacts: ``(F, n)`` booleans, which feet are planted per frame, one column per joint of
            ``feet`` (default :func:`animkit.contacts.foot_contacts`).
        blend: seconds over which the corrections blend in before and out after each contact
            (finite, >= 0, at most the motion's duration or 0.1 s, whichever is longer).
        feet: the joints of the contact columns (default :func:`animkit.contacts.find_feet`:
            per side the ankle and the toe).
        reach: fraction of a leg's length (hip -> knee -> ankle) the pinned ankle may be from
            the hip before the pelvis is moved (below 1 keeps the knee off full extension).
        iterations: projection sweeps of the pelvis adjustment.

    Returns:
        A new :class:`~animkit.Motion`. The steps:

        1. per contact interval of each foot column one pinned position: the median of the
           joint's horizontal positions over the interval, at the joint's ground height (the
           median of its heights over all its contact frames);
        2. per leg and frame an ankle target: the ankle's pin where the ankle is planted,
           otherwise, where only a toe is, the ankle moved by the toe's correction (the foot's
           world orientation is kept, so the toe lands on its pin);
        3. the corrections blend in over ``blend`` seconds before a contact and out after it
           (a smoothstep weight; the nearest contact's correction is held, and between two
           contacts less than ``2 blend`` apart it goes smoothly from one to the other);
        4. where a target is beyond ``reach`` of the leg's length from the hip, the body root
           (:func:`animkit.body.body_root`) is shifted by the smallest amount that brings every
           constrained hip within reach (alternating projections onto the reach spheres);
        5. the legs are solved by analytic two-bone IK over all frames at once
           (:func:`animkit.ik.solve_motion` with ``method="analytic"``), the foot keeping its
           original world orientation. Frames with no correction (weight 0) keep their
           rotations bit for bit; joints outside the legs move only with the root shift.

    Raises:
        MotionError: contacts of the wrong shape or type, unknown feet, a bad ``blend``.
    """
    m = _check_motion(motion)
    b = _number(blend, "blend")
    if b < 0:
        raise MotionError(f"blend must not be negative, got {b}")
    limit = max(m.duration, 0.1)
    if b > limit:
        raise MotionError(
            f"blend = {b:g} s is longer than the motion ({m.duration:g} s); use at most {limit:g} s"
        )
    r = _number(reach, "reach")
    if not 0 < r <= 1:
        raise MotionError(f"reach must be within (0, 1], got {r}")
    mat = _up_matrix(m, "cleanup_foot_skate")
    y = m if mat is None else _change_axes(m, mat)
    idx, c = _contact_columns(y, contacts, feet)  # contacts found in Y-up
    out = _cleanup_y_up(y, idx, c, b, r, iterations)
    return out if mat is None else _change_axes(out, mat.T, m.skeleton)


def _cleanup_y_up(
    m: Motion, idx: NDArray, c: NDArray, b: float, r: float, iterations: int
) -> Motion:
    """:func:`cleanup_foot_skate` of a Y-up motion, arguments checked."""
    from .body import body_root
    from .ik import solve_motion
    from .kinematics import world_rotations
    from .trajectory import facing_directions

    legs = _legs(m, idx)
    sk = m.skeleton
    par = sk.parents
    nf = m.num_frames
    pos = m.joint_positions()
    pins = np.stack([_pins(pos[:, j], c[:, k]) for k, j in enumerate(idx)], axis=1)
    wq = world_rotations(sk, m.rotations)
    facing = facing_directions(m)
    poles: dict[str, NDArray] = {}
    targets: dict[str, NDArray] = {}
    orient: dict[str, NDArray] = {}
    hips, lmax, tg, act, weights = [], [], [], [], []
    for a, toes in legs:
        ankle = int(idx[a])
        on_a = c[:, a]
        # the foot's turn that puts the toe on its pin while the ankle is on its own (frames
        # where both are planted), held through the rest of the contact
        turn = np.zeros((nf, 3))
        both = np.zeros(nf, dtype=bool)
        toe_col = toes[0] if toes else None
        if toe_col is not None:
            toe = int(idx[toe_col])
            both = on_a & c[:, toe_col]
            if both.any():
                v0 = pos[both, toe] - pos[both, ankle]
                v1 = pins[both, toe_col] - pins[both, a]
                turn[both] = quat_to_rotvec(quat_between(v0, v1))
                turn, _ = _spread(turn, both, m.frame_time, 0.0)
        delta = np.where(on_a[:, None], pins[:, a] - pos[:, ankle], np.nan)
        for k in toes:  # toe-only contact: the ankle follows the (turned) foot from the toe pin
            j = int(idx[k])
            free = np.isnan(delta).any(-1) & c[:, k]
            if free.any():
                foot = quat_apply(quat_from_rotvec(turn[free]), pos[free, j] - pos[free, ankle])
                delta[free] = pins[free, k] - foot - pos[free, ankle]
        on = ~np.isnan(delta).any(-1)
        full, w = _spread(np.nan_to_num(delta), on, m.frame_time, b)
        t = pos[:, ankle] + w[:, None] * full
        knee = int(par[ankle])
        hip = int(par[knee])
        length = np.linalg.norm(pos[:, knee] - pos[:, hip], axis=-1) + np.linalg.norm(
            pos[:, ankle] - pos[:, knee], axis=-1
        )
        # the knee's pole: in the plane the knee already bends in, and forward along the foot
        # where the leg is nearly straight (that plane is then noise, and a knee bent in it
        # would swing between frames)
        line = _unit(pos[:, ankle] - pos[:, hip])
        kv = pos[:, knee] - pos[:, hip]
        bend = kv - np.sum(kv * line, -1)[:, None] * line
        fwd = pos[:, int(idx[toe_col])] - pos[:, ankle] if toe_col is not None else facing
        fwd = fwd - np.sum(fwd * line, -1)[:, None] * line
        pole_dir = bend / length[:, None] + POLE_BIAS * _unit(fwd)
        poles[sk.names[ankle]] = pos[:, knee] + length[:, None] * _unit(pole_dir)
        hips.append(pos[:, hip])
        lmax.append(r * length)
        tg.append(t)
        act.append(w > 0)
        name = sk.names[ankle]
        targets[name] = t  # the free-side part of the root shift is added below
        weights.append(w)
        q = quat_mul(quat_from_rotvec(w[:, None] * turn), wq[:, ankle])
        orient[name] = np.where((w > 0)[:, None], q, np.nan)
    if not targets or not any(a.any() for a in act):
        return m.replace()
    # 4. the root shift: smallest move of the hips that puts every target within reach, then
    # smoothed over the blend time (it can rise and fall within a few frames where a contact
    # starts or ends) and projected again, so that it stays enough
    d = _project_hips(np.zeros((nf, 3)), hips, lmax, tg, act, iterations)
    if b > 0 and np.any(d):
        from scipy.ndimage import gaussian_filter1d, maximum_filter1d

        n = np.linalg.norm(d, axis=-1)
        wide = maximum_filter1d(n, size=2 * round(b / m.frame_time) + 1, mode="nearest")
        d = _unit(gaussian_filter1d(d, sigma=0.5 * b / m.frame_time, axis=0, mode="nearest"))
        d = gaussian_filter1d(
            d * wide[:, None], sigma=0.5 * b / m.frame_time, axis=0, mode="nearest"
        )
        d = _project_hips(d, hips, lmax, tg, act, iterations)
    rot = m.rotations
    root = m.root_positions
    trans = m.translations
    if np.any(d):
        br = body_root(m)
        if br == 0:
            root = root + d
        else:
            wr = wq[:, par[br]]  # (F, 4) the world rotation of the body's parent
            tr = np.array(m.local_translations())
            tr[:, br] += quat_apply(quat_conjugate(wr), d)
            tr[:, 0] = m.root_positions if trans is None else trans[:, 0]
            trans = tr
    shifted = Motion._from_owned(
        sk,
        np.array(rot),
        np.array(root),
        m.frame_time,
        translations=None if trans is None else np.array(trans),
        scales=m.scales,
        name=m.name,
    )
    # a free foot moves with the root: the part (1 - w) of the shift goes into the target, so
    # that the correction fades into the shifted original where the weight falls to 0
    for (name, t), w in zip(list(targets.items()), weights, strict=True):
        targets[name] = np.where((w > 0)[:, None], t + (1.0 - w)[:, None] * d, np.nan)
    poles = {name: pl + d for name, pl in poles.items()}  # the knees move with the root
    out = solve_motion(shifted, targets, orientations=orient, method="analytic", pole=poles)
    return out.replace(name=m.name)


@dataclass(frozen=True)
class FootSkateReport:
    """Before/after figures of a foot-skate cleanup (lengths in the motion's units).

    Attributes:
        sliding_before, sliding_after: :func:`animkit.contacts.foot_sliding` (units/s) of the
            two motions with the same contacts.
        max_deviation: largest distance of any joint from its original position.
        max_root_shift: largest move of the body root (the pelvis adjustment).
        max_other_deviation: largest move of a joint outside the legs beyond the root shift
            (0 up to rounding: only the legs are re-posed).
        max_jump_before, max_jump_after: largest frame-to-frame move of any joint.
        max_accel_before, max_accel_after: largest second difference of any joint's position
            per frame (a pop shows here first).
        body_height: the body's height (for relative bounds).
        feet: names of the contact columns' joints.
        contact_frames: per foot column, how many frames it is in contact (a foot with 0 had
            nothing to clean; with no contacts at all the sliding figures are ``nan``).

    Motions that are not Y-up (:func:`animkit.up_axis.detect_up` of ``before``) are measured
    turned Y-up, so "horizontal" is the file's own ground plane.
    """

    sliding_before: float
    sliding_after: float
    max_deviation: float
    max_root_shift: float
    max_other_deviation: float
    max_jump_before: float
    max_jump_after: float
    max_accel_before: float
    max_accel_after: float
    body_height: float
    feet: tuple[str, ...] = ()
    contact_frames: tuple[int, ...] = ()

    @property
    def sliding_drop(self) -> float:
        """The fraction of the sliding removed (1 = all of it); ``nan`` when there was no
        sliding to measure (no foot in contact for two consecutive frames)."""
        if not self.sliding_before > 0:
            return float("nan")
        return 1.0 - self.sliding_after / self.sliding_before

    def __str__(self) -> str:
        h = self.body_height
        rows = [
            ("foot sliding (units/s)", self.sliding_before, self.sliding_after),
            ("max frame-to-frame move", self.max_jump_before, self.max_jump_after),
            ("max frame-to-frame accel.", self.max_accel_before, self.max_accel_after),
        ]
        lines = [f"{'':28s} {'before':>10s} {'after':>10s}"]
        lines += [f"{name:28s} {a:10.4g} {b:10.4g}" for name, a, b in rows]
        if np.isnan(self.sliding_before):
            lines.append("sliding removed: n/a (no foot contacts: nothing to clean)")
        elif np.isnan(self.sliding_drop):
            lines.append("sliding removed: n/a (the feet did not slide)")
        else:
            lines.append(f"sliding removed: {100 * self.sliding_drop:.1f}%")
        if self.feet:
            lines.append(
                "contact frames: "
                + ", ".join(f"{n} {k}" for n, k in zip(self.feet, self.contact_frames, strict=True))
            )
        lines.append(
            f"max joint deviation {self.max_deviation:.4g} ({self.max_deviation / h:.3f} body "
            f"heights), root shift {self.max_root_shift:.4g}, other joints "
            f"{self.max_other_deviation:.2g}"
        )
        return "\n".join(lines)


def foot_skate_report(
    before: Motion,
    after: Motion,
    contacts: ArrayLike | None = None,
    *,
    feet: Sequence[str | int] | None = None,
) -> FootSkateReport:
    """Figures comparing a motion and its cleaned version (see :class:`FootSkateReport`).

    ``contacts`` (default :func:`animkit.contacts.foot_contacts` of ``before``) are used for
    both, so the sliding is measured over the same frames.

    Raises:
        MotionError: motions of different skeletons or lengths, contacts of the wrong shape.
    """
    from .body import body_root
    from .contacts import body_height, foot_sliding

    a = _check_motion(before, "before")
    b = _check_motion(after, "after")
    if not a.skeleton.same_topology(b.skeleton) or a.num_frames != b.num_frames:
        raise MotionError(
            f"before and after must be the same skeleton and length, got {a.num_frames} and "
            f"{b.num_frames} frames"
        )
    mat = _up_matrix(a, "foot_skate_report")
    if mat is not None:  # measure in Y-up: the horizontal plane is the file's ground
        a, b = _change_axes(a, mat), _change_axes(b, mat)
    idx, c = _contact_columns(a, contacts, feet)
    p0, p1 = a.joint_positions(), b.joint_positions()
    br = body_root(a)
    shift = p1[:, br] - p0[:, br]
    legs = _legs(a, idx)
    par = a.skeleton.parents
    leg = np.zeros(len(a.skeleton), dtype=bool)
    for col, _ in legs:
        hip = int(par[int(par[int(idx[col])])])
        for j in range(len(a.skeleton)):  # strict descendants of the hip
            k = int(par[j])
            while k >= 0 and k != hip:
                k = int(par[k])
            leg[j] |= k == hip
    above = np.zeros(len(a.skeleton), dtype=bool)  # static joints above the body (Bandai's
    k = int(par[br])  # ground-level joint_Root) do not follow the shift
    while k >= 0:
        above[k] = True
        k = int(par[k])
    other = np.linalg.norm((p1 - p0)[:, ~leg & ~above] - shift[:, None], axis=-1)

    def jump(p: NDArray, n: int) -> float:
        return float(np.linalg.norm(np.diff(p, n, axis=0), axis=-1).max()) if len(p) > n else 0.0

    return FootSkateReport(
        sliding_before=foot_sliding(a, c, idx),
        sliding_after=foot_sliding(b, c, idx),
        max_deviation=float(np.linalg.norm(p1 - p0, axis=-1).max()),
        max_root_shift=float(np.linalg.norm(shift, axis=-1).max()),
        max_other_deviation=float(other.max()) if other.size else 0.0,
        max_jump_before=jump(p0, 1),
        max_jump_after=jump(p1, 1),
        max_accel_before=jump(p0, 2),
        max_accel_after=jump(p1, 2),
        body_height=body_height(a),
        feet=tuple(a.skeleton.names[int(j)] for j in idx),
        contact_frames=tuple(int(k) for k in c.sum(axis=0)),
    )
