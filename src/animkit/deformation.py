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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import MotionError
from .motion import Motion, Posture
from .rotations import quat_conjugate, quat_from_rotvec, quat_mul, quat_to_rotvec

__all__ = [
    "smoothstep",
    "time_warp",
    "warp",
    "warp_ik",
    "warp_weights",
]

#: slack (seconds) when checking times against a motion's range, for frame times written in
#: files to a few digits
_TIME_TOL = 1e-9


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


def _number(x: Any, what: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise MotionError(f"{what} must be a number of seconds, got {x!r}") from None
    if not np.isfinite(v):
        raise MotionError(f"{what} must be finite, got {v}")
    return v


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
        idx = np.nonzero(w > 0)[0]
        if idx.size == 0:
            continue
        wi = w[idx]
        src = cur.sample_arrays([k])
        drot, droot = dests[i]
        d = quat_mul(drot, quat_conjugate(src.rotations[0]))  # (J, 4)
        rv = quat_to_rotvec(d)  # shortest arc, angle in [0, pi]
        rot[idx] = quat_mul(quat_from_rotvec(wi[:, None, None] * rv[None]), rot[idx])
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
        rot[idx] /= np.linalg.norm(rot[idx], axis=-1, keepdims=True)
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
        out_t = np.arange(int(np.floor(d / dt + 1e-9)) + 1) * dt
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
    out_t = np.arange(int(np.floor(to[-1] / dt + 1e-9)) + 1) * dt
    return np.asarray(PchipInterpolator(to, ts, extrapolate=False)(np.clip(out_t, 0, to[-1])))
