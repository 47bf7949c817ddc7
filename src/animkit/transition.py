"""Clips, connection, transition and inertialization (the course's motion transitions).

* :class:`Clip`: the used range of a motion with the end of its blend-in interval, the start
  of its blend-out interval and key times (seconds of the motion), saved beside the motion as
  a small JSON file. This is the *transition* clip description; it is not the clip
  *protocol* :class:`animkit.clip.Clip` that :class:`~animkit.action.Action` and the viewer
  play (a :class:`~animkit.Motion` is such a protocol clip).
* :func:`connect`: b after a, b moved so that it starts where a ended (root frame, facing,
  a named segment such as the planted foot, or not at all).
* :func:`crossfade`: a's blend-out interval overlapped with b's blend-in interval, postures
  blended by :func:`animkit.interpolation.interpolate` with a smooth (C1) weight.
* :func:`find_transition`: the best pair of frames by windowed pose distance (motion graphs).
* :func:`inertialize`: switch at once and decay the offset (critically damped spring in
  halflife form, Bollo's quintic polynomial, or dead blending).
* :class:`Sequencer`: a stream of queued clips stepped with ``dt``, its state visible.

Placement. Root, facing and trajectory come from the joint that carries the body
(:func:`animkit.body.body_root`): for the Bandai Namco files, whose static ``joint_Root``
stays on the ground while its child ``Hips`` moves, the body (``Hips``) is moved and the
ground joint stays. A placement is a rigid transform ``x -> q x + d`` (``q`` a rotation,
``d`` a translation) applied to the body's world frame of every frame; the joints above the
body keep their own values (joint scales above the body are not accounted for).

Alignment (``align``):

* ``"root"``: the body's full world frame of b's first frame is put on a's last frame.
* ``"facing"``: heading and ground position only (SPEC 11: the yaw, the atan2 of the forward
  axis' x and z, and the position with y = 0): ``q`` a rotation about +Y by the heading
  difference, ``d`` horizontal.
* ``"segment:<name>"``: the named joint's ground position in b's first frame is put where it
  is in a's last frame, turned about +Y by that segment's change of heading, so a planted foot
  does not slide at the junction.
* ``"foot"``: ``"segment:"`` with the planted foot: of the two feet (the foot/ankle joint of
  each side, :func:`animkit.contacts.find_feet`), the one lowest over a's last frame and b's
  first frame together (the course's "aligned on the planted foot", chosen per junction, so a
  sequence of clips starting on different feet works); ``"facing"`` when there are no feet.
* ``"none"``: b as it is.

Two motions go together when their skeletons have the same joint names and parents (else
:class:`~animkit.errors.MotionError`); offsets may differ (another performer of the same
rig), and the result is on a's skeleton. Times are seconds, positions in the motion's units,
quaternions (w, x, y, z).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import finite_number as _finite
from .body import body_root
from .clip import PoseArrays
from .errors import MotionError, ParseError
from .interpolation import interpolate
from .kinematics import end_site_positions, forward_kinematics_arrays
from .motion import Motion, Posture
from .rotations import (
    matrix_to_quat,
    quat_apply,
    quat_conjugate,
    quat_from_rotvec,
    quat_mul,
    quat_to_rotvec,
)
from .skeleton import Skeleton
from .trajectory import forward_axis, ground_frames, yaw_quaternions

__all__ = [
    "Clip",
    "Sequencer",
    "connect",
    "crossfade",
    "find_transition",
    "inertialize",
    "load_clip",
    "polynomial_decay",
    "smoothstep",
    "spring_decay",
    "spring_settle_time",
]

_UP = 1
_EPS_T = 1e-9
_DEFAULT_FADE = 0.3  # seconds: crossfade / polynomial / dead-blending duration for Motions
_FORMAT = "animkit.clip"

Align = str  # "root" | "facing" | "foot" | "segment:<name>" | "none"
Method = Literal["spring", "polynomial", "dead_blending"]


# ------------------------------------------------------------------------------------------
# small helpers
# ------------------------------------------------------------------------------------------


def smoothstep(s: ArrayLike) -> NDArray[np.float64]:
    """The C1 weight ``3 s^2 - 2 s^3`` of ``s`` clipped to ``[0, 1]`` (0 -> 0, 1 -> 1, zero
    slope at both ends)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _check_skeletons(a: Skeleton, b: Skeleton, what: str) -> None:
    if a is b:
        return
    if not a.same_topology(b):
        raise MotionError(
            f"{what}: the motions are on different skeletons ({a!r} vs {b!r}: joint names or "
            "topology differ); retarget one first"
        )


def _grid_count(length: float, ft: float) -> int:
    """Frames on a grid of step ``ft`` over ``[0, length]``."""
    return math.floor(length / ft + 1e-6) + 1


def _full_arrays(sk: Skeleton, arr: PoseArrays, n: int, tr: bool, sc: bool) -> PoseArrays:
    """Arrays with translations / scales filled in when ``tr`` / ``sc`` ask for them."""
    t = arr.translations
    if tr and t is None:
        t = np.broadcast_to(sk.offsets, (n, len(sk), 3))
    s = arr.scales
    if sc and s is None:
        s = np.ones((n, len(sk), 3))
    return PoseArrays(arr.rotations, arr.root_positions, t, s)


def _cat(sk: Skeleton, parts: list[PoseArrays]) -> PoseArrays:
    parts = [p for p in parts if len(p.rotations)]
    tr = any(p.translations is not None for p in parts)
    sc = any(p.scales is not None for p in parts)
    full = [_full_arrays(sk, p, len(p.rotations), tr, sc) for p in parts]
    return PoseArrays(
        np.concatenate([p.rotations for p in full]),
        np.concatenate([p.root_positions for p in full]),
        np.concatenate([p.translations for p in full]) if tr else None,
        np.concatenate([p.scales for p in full]) if sc else None,
    )


def _motion(sk: Skeleton, arr: PoseArrays, ft: float, name: str) -> Motion:
    # rotations here are input frames, slerps and products of unit quaternions: unit to
    # rounding, so they are taken as they are (input frames stay bit for bit)
    rot = np.array(arr.rotations, dtype=np.float64)
    return Motion._from_owned(
        sk,
        rot,
        np.array(arr.root_positions, dtype=np.float64),
        ft,
        translations=None if arr.translations is None else np.array(arr.translations),
        scales=None if arr.scales is None else np.array(arr.scales),
        name=name,
    )


def _slice(arr: PoseArrays, sl: slice) -> PoseArrays:
    return PoseArrays(
        arr.rotations[sl],
        arr.root_positions[sl],
        None if arr.translations is None else arr.translations[sl],
        None if arr.scales is None else arr.scales[sl],
    )


# ------------------------------------------------------------------------------------------
# Clip
# ------------------------------------------------------------------------------------------


class Clip:
    """The used range of a motion with its blend intervals and key times (the course's clip).

    Not to be confused with :class:`animkit.clip.Clip`, the playback *protocol* (skeleton,
    duration, sampling) that :class:`~animkit.action.Action` and the viewer play: this class
    describes which part of a :class:`~animkit.Motion` a transition uses.

    Args:
        motion: the motion (a :class:`~animkit.Motion`).
        begin: start of the used range, seconds of the motion (default 0).
        end: end of the used range (default ``motion.duration``).
        blend_in: end of the blend-in interval ``[begin, blend_in]`` (default begin + 25% of
            the range).
        blend_out: start of the blend-out interval ``[blend_out, end]`` (default end - 25%).
        key_times: ``(K,)`` increasing key times within ``[begin, end]`` (e.g. heel strikes).

    Raises:
        MotionError: naming the field, unless ``0 <= begin <= blend_in < blend_out <= end <=
            motion.duration`` and every time is finite.
    """

    __slots__ = ("_begin", "_blend_in", "_blend_out", "_end", "_key_times", "_motion")

    def __init__(
        self,
        motion: Motion,
        *,
        begin: float | None = None,
        end: float | None = None,
        blend_in: float | None = None,
        blend_out: float | None = None,
        key_times: ArrayLike = (),
    ) -> None:
        if not isinstance(motion, Motion):
            raise MotionError(f"Clip: motion must be a Motion, got {type(motion).__name__}")
        if motion.num_frames < 2:
            raise MotionError("Clip: motion must have at least two frames")
        dur = motion.duration
        b = 0.0 if begin is None else _finite(begin, "Clip begin")
        e = dur if end is None else _finite(end, "Clip end")
        tol = 1e-9 * max(dur, 1.0)
        if not -tol <= b <= dur + tol:
            raise MotionError(f"Clip begin {b} is outside the motion [0, {dur:.6g}] s")
        if not -tol <= e <= dur + tol:
            raise MotionError(f"Clip end {e} is outside the motion [0, {dur:.6g}] s")
        b, e = min(max(b, 0.0), dur), min(max(e, 0.0), dur)
        if not e > b:
            raise MotionError(f"Clip end ({e}) must be after begin ({b})")
        bi = b + 0.25 * (e - b) if blend_in is None else _finite(blend_in, "Clip blend_in")
        bo = e - 0.25 * (e - b) if blend_out is None else _finite(blend_out, "Clip blend_out")
        if not b <= bi <= e:
            raise MotionError(f"Clip blend_in ({bi}) must be within [begin, end] = [{b}, {e}]")
        if not b <= bo <= e:
            raise MotionError(f"Clip blend_out ({bo}) must be within [begin, end] = [{b}, {e}]")
        if not bi < bo:
            raise MotionError(f"Clip blend_in ({bi}) must be before blend_out ({bo})")
        try:
            kt = np.array(key_times, dtype=np.float64)
        except (TypeError, ValueError):
            raise MotionError("Clip key_times must be a sequence of numbers") from None
        if kt.ndim > 1:
            raise MotionError(f"Clip key_times must be 1-D (K,) seconds, got shape {kt.shape}")
        kt = kt.reshape(-1)
        if not np.all(np.isfinite(kt)):
            raise MotionError("Clip key_times must be finite")
        if kt.size and (np.any(np.diff(kt) < 0) or kt[0] < b - tol or kt[-1] > e + tol):
            raise MotionError(f"Clip key_times must be increasing and within [{b}, {e}]")
        kt.setflags(write=False)
        self._motion = motion
        self._begin, self._end, self._blend_in, self._blend_out = b, e, bi, bo
        self._key_times = kt

    # ------------------------------------------------------------ attributes

    @property
    def motion(self) -> Motion:
        return self._motion

    @property
    def begin(self) -> float:
        """Start of the used range (seconds of the motion)."""
        return self._begin

    @property
    def end(self) -> float:
        """End of the used range (seconds of the motion)."""
        return self._end

    @property
    def blend_in(self) -> float:
        """End of the blend-in interval ``[begin, blend_in]``."""
        return self._blend_in

    @property
    def blend_out(self) -> float:
        """Start of the blend-out interval ``[blend_out, end]``."""
        return self._blend_out

    @property
    def key_times(self) -> NDArray[np.float64]:
        """``(K,)`` key times (seconds of the motion)."""
        return self._key_times

    @property
    def duration(self) -> float:
        """``end - begin`` seconds."""
        return self._end - self._begin

    @property
    def skeleton(self) -> Skeleton:
        return self._motion.skeleton

    def replace(self, **changes: Any) -> Clip:
        """A new clip with some of ``motion, begin, end, blend_in, blend_out, key_times``."""
        kw: dict[str, Any] = dict(
            motion=self._motion,
            begin=self._begin,
            end=self._end,
            blend_in=self._blend_in,
            blend_out=self._blend_out,
            key_times=self._key_times,
        )
        unknown = set(changes) - set(kw)
        if unknown:
            raise MotionError(f"unknown Clip fields: {sorted(unknown)}")
        kw.update(changes)
        m = kw.pop("motion")
        return Clip(m, **kw)

    def sample_arrays(self, times: ArrayLike) -> PoseArrays:
        """Poses at ``times`` ``(T,)`` seconds *of the motion* (clamped to the used range):
        the motion's own frames where a time is on its frame grid, else slerped."""
        m = self._motion
        t = np.clip(np.asarray(times, dtype=np.float64).reshape(-1), self._begin, self._end)
        # times on the frame grid give the motion's own frames, bit for bit (and no slerp)
        x = t / m.frame_time
        k = np.rint(x)
        on = np.abs(x - k) < 1e-6
        if on.all():
            idx = np.clip(k.astype(np.int64), 0, m.num_frames - 1)
            return PoseArrays(
                m.rotations[idx],
                m.root_positions[idx],
                None if m.translations is None else m.translations[idx],
                None if m.scales is None else m.scales[idx],
            )
        arr = m.sample_arrays(t, "clamp")
        if on.any():
            idx = np.clip(k[on].astype(np.int64), 0, m.num_frames - 1)
            rot = np.array(arr.rotations)
            rot[on] = m.rotations[idx]
            root = np.array(arr.root_positions)
            root[on] = m.root_positions[idx]
            tr = arr.translations
            if tr is not None:
                tr = np.array(tr)
                tr[on] = m.translations[idx]
            sc = arr.scales
            if sc is not None:
                sc = np.array(sc)
                sc[on] = m.scales[idx]
            arr = PoseArrays(rot, root, tr, sc)
        return arr

    def segment(self, frame_time: float | None = None) -> Motion:
        """The used range as a Motion: frames at ``begin + k * frame_time`` (default the
        motion's frame time) up to ``end``; frames equal the motion's own where ``begin`` is
        on its frame grid."""
        ft = self._motion.frame_time if frame_time is None else float(frame_time)
        n = _grid_count(self.duration, ft)
        arr = self.sample_arrays(self._begin + np.arange(n) * ft)
        return _motion(self.skeleton, arr, ft, self._motion.name)

    # ------------------------------------------------------------ construction

    @classmethod
    def from_gait(cls, motion: Motion, *, side: Literal["right", "left"] | None = "right") -> Clip:
        """The course's walk clip from the heel strikes of
        :func:`animkit.blending.gait_key_times` (alternating feet ``s0, s1, s2, s3, s4``,
        starting with a strike of ``side``'s foot; ``None``: whichever strikes first).

        The course's keys are (right off, right down, left off, left down, right off) with
        begin = k0, blend-in end = k1, blend-out start = k3, end = k4: begin and end on the
        same phase (a plain connection joins like to like) and the blend-out start one
        double-support phase before the end, near the phase of the begin that lands on it.
        Heel strikes alone have no toe-off keys, and taking strikes 0, 1, 3, 4 literally would
        land the next clip's begin (a strike of one foot) on a strike of the *other* foot.
        The same rule on strikes is therefore begin = s0, blend_in = s1 (half a cycle),
        blend_out = s2 (one cycle after begin: the same foot striking), end = s4 (two
        cycles: the same foot again). ``key_times`` holds ``s0 .. s4``. On the Bandai walks
        this gives 9% less foot sliding in ``crossfade(clip, clip)`` than strikes 0, 1, 3, 4,
        and clips of different walks that all start on the same foot join in phase.

        A looping walk shorter than that (the built-in walk: two cycles, four strikes) gives
        its clip as ``Clip.from_gait(connect(walk, walk))``.

        Raises:
            MotionError: fewer than five alternating heel strikes (two gait cycles) from the
                first strike of ``side``.
        """
        from .blending import gait_key_times, heel_strikes

        if side not in ("right", "left", None):
            raise MotionError(f"Clip.from_gait: side must be 'right', 'left' or None, got {side!r}")
        if not isinstance(motion, Motion):
            raise MotionError(
                f"Clip.from_gait: expected a sampled Motion, got {type(motion).__name__}; "
                "sample a keyframe motion first with .to_motion(fps)"
            )
        try:
            k = gait_key_times([motion])[0]
        except MotionError:
            raise MotionError(
                f"Clip.from_gait: no gait found in {motion.name or 'the motion'} (fewer than "
                "two foot contacts); give the clip's times to Clip(motion, begin=, blend_in=, "
                "blend_out=, end=)"
            ) from None
        if side is not None and k.size:
            sides = {round(t / motion.frame_time): sd for t, sd in heel_strikes(motion)}
            if sides.get(round(k[0] / motion.frame_time)) != side[0]:
                k = k[1:]
        if k.size < 5:
            raise MotionError(
                f"Clip.from_gait: {motion.name or 'the motion'} has {k.size} alternating heel "
                f"strikes from a {side or 'first'} one; a walk clip needs five (two gait "
                "cycles): give the times to Clip(), or for a looping walk take "
                "Clip.from_gait(connect(walk, walk))"
            )
        return cls(motion, begin=k[0], blend_in=k[1], blend_out=k[2], end=k[4], key_times=k[:5])

    # ------------------------------------------------------------ files

    def to_dict(self, motion_file: str | None = None) -> dict[str, Any]:
        """The JSON-able description (``motion_file``: the motion's file name, relative)."""
        return {
            "format": _FORMAT,
            "version": 1,
            "motion": motion_file,
            "begin": self._begin,
            "end": self._end,
            "blend_in": self._blend_in,
            "blend_out": self._blend_out,
            "key_times": [float(k) for k in self._key_times],
        }

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the clip as JSON: ``path`` is the motion file (``walk.bvh`` writes
        ``walk.clip.json`` beside it) or the ``.json`` file itself. The write is atomic
        (temp file + ``os.replace``). Returns the JSON path."""
        from .io._atomic import atomic_write_text

        p = Path(path)
        if p.suffix.lower() == ".json":
            jpath = p
            src = getattr(self._motion.source, "path", None)
            mfile = None
            if src:
                sp = Path(src)
                try:
                    mfile = os.path.relpath(sp, jpath.parent)
                except ValueError:
                    mfile = str(sp)
        else:
            jpath = p.with_name(p.stem + ".clip.json")
            mfile = p.name
        text = json.dumps(self.to_dict(mfile), indent=2) + "\n"
        atomic_write_text(jpath, text)
        return jpath

    @classmethod
    def load(cls, path: str | os.PathLike[str], motion: Motion | None = None) -> Clip:
        """Read a clip JSON (``walk.clip.json``, or the motion path ``walk.bvh`` whose JSON
        lies beside it). ``motion``: the motion it describes (default: the file named in the
        JSON's ``motion`` field, relative to the JSON).

        Raises:
            ParseError: naming the file and the field when the JSON is malformed.
            MotionError: when the times do not fit the motion.
        """
        p = Path(path)
        if p.suffix.lower() != ".json":
            p = p.with_name(p.stem + ".clip.json")
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ParseError("no such clip file", p) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ParseError(f"cannot read the clip file: {exc}", p) from None
        except json.JSONDecodeError as exc:
            raise ParseError(f"invalid JSON: {exc.msg}", p, line=exc.lineno) from None
        if not isinstance(data, dict):
            raise ParseError("expected a JSON object", p)
        if data.get("format", _FORMAT) != _FORMAT:
            raise ParseError(f"format must be {_FORMAT!r}", p, field="format")
        vals: dict[str, float | None] = {}
        for k in ("begin", "end", "blend_in", "blend_out"):
            v = data.get(k)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            ):
                raise ParseError(f"{k} must be a finite number, got {v!r}", p, field=k)
            vals[k] = None if v is None else float(v)
        kt = data.get("key_times", [])
        if not isinstance(kt, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in kt
        ):
            raise ParseError("key_times must be a list of finite numbers", p, field="key_times")
        if motion is None:
            mf = data.get("motion")
            if not isinstance(mf, str) or not mf:
                raise ParseError("the clip names no motion file; pass motion=", p, field="motion")
            from .io import load_motion

            mpath = (p.parent / mf).resolve()
            if not mpath.is_file():
                raise ParseError(f"motion file {mf!r} not found beside the clip", p, "motion")
            motion = load_motion(mpath)
        try:
            return cls(motion, key_times=kt, **vals)
        except MotionError as exc:
            raise MotionError(f"{p}: {exc}") from None

    def __repr__(self) -> str:
        nm = f" {self._motion.name!r}" if self._motion.name else ""
        return (
            f"<transition.Clip{nm}: [{self._begin:.4g}, {self._end:.4g}] s, blend-in to "
            f"{self._blend_in:.4g}, blend-out from {self._blend_out:.4g}>"
        )


def load_clip(path: str | os.PathLike[str], motion: Motion | None = None) -> Clip:
    """:meth:`Clip.load`: a clip JSON and (unless given) the motion file it names."""
    return Clip.load(path, motion)


def _as_clip(x: Any, what: str) -> Clip:
    if isinstance(x, Clip):
        return x
    if isinstance(x, Motion):
        if x.num_frames < 2:
            raise MotionError(f"{what} must have at least two frames, got {x.num_frames}")
        return Clip(x)
    raise MotionError(f"{what} must be a Motion or a transition.Clip, got {type(x).__name__}")


# ------------------------------------------------------------------------------------------
# placement: rigid transforms of the body
# ------------------------------------------------------------------------------------------


_FWD_FRAMES = 512


def _forward(motion: Motion) -> NDArray[np.float64]:
    """:func:`animkit.trajectory.forward_axis`, estimated over at most 512 frames spread over
    the motion (all frames of a shorter one)."""
    n = motion.num_frames
    if n <= _FWD_FRAMES:
        return forward_axis(motion)
    return forward_axis(motion[:: math.ceil(n / _FWD_FRAMES)])


class _Body:
    """What placement needs to know about one motion: the body joint and its forward axis."""

    __slots__ = ("body", "fwd", "sk")

    def __init__(self, motion: Motion, skeleton: Skeleton | None = None) -> None:
        self.sk = motion.skeleton if skeleton is None else skeleton
        self.body = body_root(motion)
        self.fwd = _forward(motion)


def _world_body(sk: Skeleton, arr: PoseArrays, body: int):
    """Body world quaternion (T, 4) and position (T, 3), parent world frame (T, 4), (T, 3)
    (identity / zero for the root), and the FK positions (T, J, 3)."""
    fr = forward_kinematics_arrays(sk, *arr)
    r = fr.rotations[:, body]
    r = r / np.linalg.norm(r, axis=-2, keepdims=True)
    wq = matrix_to_quat(r)
    wp = fr.positions[:, body]
    if body == 0:
        pq = np.zeros((len(wq), 4))
        pq[:, 0] = 1.0
        pp = np.zeros((len(wq), 3))
    else:
        par = sk.parents[body]
        pr = fr.rotations[:, par]
        pr = pr / np.linalg.norm(pr, axis=-2, keepdims=True)
        pq = matrix_to_quat(pr)
        pp = fr.positions[:, par]
    return wq, wp, pq, pp, fr


def _chain_frames(sk: Skeleton, arr: PoseArrays, body: int):
    """:func:`_world_body`'s frames (no scales) from the joints above the body only: their
    local rotations and translations composed down the chain (a few joints, not full FK)."""
    chain = []
    j = body
    while j >= 0:
        chain.append(j)
        j = int(sk.parents[j])
    chain.reverse()
    rot, tr = arr.rotations, arr.translations
    q = rot[:, chain[0]]
    p = np.asarray(arr.root_positions, dtype=np.float64)
    pq, pp = q, p
    for j in chain[1:]:
        t = sk.offsets[j] if tr is None else tr[:, j]
        pq, pp = q, p
        p = p + quat_apply(q, t)
        q = quat_mul(q, rot[:, j])
    return q, p, pq, pp


def _place(sk: Skeleton, arr: PoseArrays, body: int, q: NDArray, d: NDArray) -> PoseArrays:
    """Apply ``x -> q x + d`` to the body's world frame in every frame of ``arr``."""
    q = np.asarray(q, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    rot = np.array(arr.rotations)
    if body == 0:
        rot[:, 0] = quat_mul(q, rot[:, 0])
        root = quat_apply(q, arr.root_positions) + d
        return PoseArrays(rot, root, arr.translations, arr.scales)
    if arr.scales is None:
        wq, wp, pq, pp = _chain_frames(sk, arr, body)
    else:
        wq, wp, pq, pp, _ = _world_body(sk, arr, body)
    pinv = quat_conjugate(pq)
    rot[:, body] = quat_mul(pinv, quat_mul(q, wq))
    n = len(rot)
    tr = (
        np.array(np.broadcast_to(sk.offsets, (n, len(sk), 3)))
        if arr.translations is None
        else np.array(arr.translations)
    )
    tr[:, body] = quat_apply(pinv, quat_apply(q, wp) + d - pp)
    return PoseArrays(rot, np.array(arr.root_positions), tr, arr.scales)


def _heading(v: NDArray) -> NDArray:
    return np.arctan2(v[..., 0], v[..., 2])


def _alignment(
    info: _Body,
    target: PoseArrays,
    source: PoseArrays,
    align: Align,
    target_fwd: NDArray | None = None,
    what: str = "align",
) -> tuple[NDArray, NDArray]:
    """``(q, d)`` that puts pose ``source`` (one frame, of the motion to move) onto pose
    ``target`` (one frame) by ``align``; headings use each motion's own forward axis
    (``target_fwd`` for the target, default the source's)."""
    sk, body = info.sk, info.body
    tfwd = info.fwd if target_fwd is None else target_fwd
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    if not isinstance(align, str):
        raise MotionError(f"{what} must be a string, got {type(align).__name__}")
    if align == "none":
        return ident, np.zeros(3)
    if align == "facing":
        ga, ha = ground_frames(sk, target, body, tfwd)
        gb, hb = ground_frames(sk, source, body, info.fwd)
        q = yaw_quaternions(ha[0] - hb[0])
        d = ga[0] - quat_apply(q, gb[0])
        d[_UP] = 0.0
        return q, d
    if align == "root":
        qa, pa, _, _, _ = _world_body(sk, target, body)
        qb, pb, _, _, _ = _world_body(sk, source, body)
        q = quat_mul(qa[0], quat_conjugate(qb[0]))
        return q, pa[0] - quat_apply(q, pb[0])
    if align == "foot":
        k = _planted_foot(sk, target, source)
        if k is None:  # no feet found: the ground frame
            return _alignment(info, target, source, "facing", target_fwd, what)
        return _alignment(info, target, source, f"segment:{sk.names[k]}", target_fwd, what)
    if align.startswith("segment:"):
        name = align[len("segment:") :]
        try:
            k = sk.index(name)
        except Exception:
            raise MotionError(
                f"{what}: no joint/segment {name!r} in skeleton {sk.name!r}"
            ) from None
        fa = forward_kinematics_arrays(sk, *target)
        fb = forward_kinematics_arrays(sk, *source)
        ra = fa.rotations[0, k] / np.linalg.norm(fa.rotations[0, k], axis=0, keepdims=True)
        rb = fb.rotations[0, k] / np.linalg.norm(fb.rotations[0, k], axis=0, keepdims=True)
        # the segment's change of heading: the body's facing of b turned by Ra Rb^T
        _, hb = ground_frames(sk, source, body, info.fwd)
        v = np.array([np.sin(hb[0]), 0.0, np.cos(hb[0])])
        v2 = ra @ (rb.T @ v)
        theta = _heading(v2) - hb[0]
        q = yaw_quaternions(theta)
        d = fa.positions[0, k] - quat_apply(q, fb.positions[0, k])
        d[_UP] = 0.0
        return q, d
    raise MotionError(
        f"{what} must be 'root', 'facing', 'foot', 'segment:<name>' or 'none', got {align!r}"
    )


def _planted_foot(sk: Skeleton, target: PoseArrays, source: PoseArrays) -> int | None:
    """The foot joint (one per side, not a toe) lowest over ``target``'s and ``source``'s
    frame together: the foot planted at a junction (None when the skeleton has no feet)."""
    from .contacts import find_feet
    from .skeleton import side_of

    feet = find_feet(sk)
    names = sk.names
    heels = [j for j in feet if "toe" not in names[j].lower() and side_of(names[j]) in ("l", "r")]
    heels = heels or feet
    if not heels:
        return None
    ya = forward_kinematics_arrays(sk, *target).positions[0, heels, _UP]
    yb = forward_kinematics_arrays(sk, *source).positions[0, heels, _UP]
    return heels[int(np.argmin(ya + yb))]


def _check_align(align: Any, sk: Skeleton, what: str = "align") -> None:
    if not isinstance(align, str):
        raise MotionError(f"{what} must be a string, got {type(align).__name__}")
    if align in ("root", "facing", "none", "foot"):
        return
    if align.startswith("segment:"):
        name = align[len("segment:") :]
        if name not in sk.names:
            raise MotionError(f"{what}: no joint/segment {name!r} in skeleton {sk.name!r}")
        return
    raise MotionError(
        f"{what} must be 'root', 'facing', 'foot', 'segment:<name>' or 'none', got {align!r}"
    )


def _pair(a: Any, b: Any, what: str) -> tuple[Clip, Clip]:
    ca, cb = _as_clip(a, f"{what}: a"), _as_clip(b, f"{what}: b")
    _check_skeletons(ca.skeleton, cb.skeleton, what)
    return ca, cb


# ------------------------------------------------------------------------------------------
# connect / crossfade
# ------------------------------------------------------------------------------------------


def connect(a: Motion | Clip, b: Motion | Clip, *, align: Align = "facing") -> Motion:
    """b appended after a, moved so that it starts where a ended.

    ``a`` and ``b`` are Motions or :class:`Clip` (a clip contributes its used range). b's
    first frame takes the place of a's last frame (they are the same instant), so the result
    lasts ``a.duration + b.duration`` and a cyclic clip connected to itself has no repeated
    frame. The frame rate is a's (b is sampled on a's frame interval).

    Args:
        align: ``"root"``, ``"facing"``, ``"foot"``, ``"segment:<name>"`` or ``"none"`` (module
            doc).

    Raises:
        MotionError: different skeletons (joint names or topology), an unknown alignment or
            segment name.
    """
    ca, cb = _pair(a, b, "connect")
    _check_align(align, ca.skeleton)
    sk = ca.skeleton
    ft = ca.motion.frame_time
    na = _grid_count(ca.duration, ft)
    nb = _grid_count(cb.duration, ft)
    arr_a = ca.sample_arrays(ca.begin + np.arange(na) * ft)
    arr_b = cb.sample_arrays(cb.begin + np.arange(nb) * ft)
    info = _Body(cb.motion, sk)
    tf = _forward(ca.motion)
    q, d = _alignment(info, _slice(arr_a, slice(na - 1, na)), _slice(arr_b, slice(0, 1)), align, tf)
    arr_b = _place(sk, arr_b, info.body, q, d)
    out = _cat(sk, [_slice(arr_a, slice(0, na - 1)), arr_b])
    return _motion(sk, out, ft, _name(ca, cb, "+"))


def _name(ca: Clip, cb: Clip, sep: str) -> str:
    na, nb = ca.motion.name, cb.motion.name
    return f"{na}{sep}{nb}" if na or nb else ""


def _fade_clips(a: Any, b: Any, duration: float | None, what: str) -> tuple[Clip, Clip, float]:
    """Clips and overlap length for a crossfade: Motions get blend intervals of ``duration``
    (default 0.3 s); for Clips the overlap is the shorter of a's blend-out and b's blend-in
    intervals unless ``duration`` is given."""
    ca, cb = _pair(a, b, what)
    dur = None if duration is None else _finite(duration, f"{what}: duration")
    if dur is not None and dur < 0:
        raise MotionError(f"{what}: duration must be >= 0, got {dur}")
    if isinstance(a, Motion):
        da = _DEFAULT_FADE if dur is None else dur
        da = min(da, 0.5 * ca.duration)
        ca = Clip(ca.motion, blend_in=0.0, blend_out=ca.end - da)
    if isinstance(b, Motion):
        db = _DEFAULT_FADE if dur is None else dur
        db = min(db, 0.5 * cb.duration)
        cb = Clip(cb.motion, blend_in=db, blend_out=cb.end)
    span = min(ca.end - ca.blend_out, cb.blend_in - cb.begin)
    if dur is None:
        return ca, cb, span
    if dur > ca.end - ca.blend_out + 1e-9 or dur > cb.duration + 1e-9:
        raise MotionError(
            f"{what}: duration {dur} s does not fit a's blend-out interval "
            f"({ca.end - ca.blend_out:.4g} s) and b ({cb.duration:.4g} s)"
        )
    return ca, cb, dur


def crossfade(
    a: Motion | Clip,
    b: Motion | Clip,
    *,
    duration: float | None = None,
    align: Align = "facing",
) -> Motion:
    """a, then a smooth blend into b, then b.

    b is aligned (as :func:`connect`) so that its begin lands on a's pose at a's blend-out
    start; the overlap starts there and lasts ``D`` seconds: for Clips the shorter of a's
    blend-out interval ``[blend_out, end]`` and b's blend-in interval ``[begin, blend_in]``
    (``duration`` overrides it), for Motions ``duration`` (default 0.3 s) at a's end and b's
    start. Over the overlap the weight of b is ``smoothstep(s) = 3 s^2 - 2 s^3`` of the
    normalised time (C1: zero slope at both ends) and postures are blended with
    :func:`animkit.interpolation.interpolate` (per-joint slerp, linear positions).

    Frames before the overlap are a's (sampled at ``a.begin + k dt``), frames after it are
    the aligned b's, exactly. The overlap starts on a's frame grid (a's blend-out start
    rounded to the nearest frame after begin) so that b's frames are not resampled. The
    result has a's frame interval and lasts ``(a.blend_out - a.begin) + b.duration``.

    Raises:
        MotionError: different skeletons, ``duration`` negative / NaN / longer than the
            intervals, an unknown alignment.
    """
    ca, cb, span = _fade_clips(a, b, duration, "crossfade")
    _check_align(align, ca.skeleton)
    sk = ca.skeleton
    ft = ca.motion.frame_time
    lead = round((ca.blend_out - ca.begin) / ft) * ft  # the switch on a's frame grid
    n = _grid_count(lead + cb.duration, ft)
    t = np.arange(n) * ft
    # blended frames: strictly inside the overlap (its end frames are a's and b's own)
    if span > 0:
        k0 = int(np.searchsorted(t, lead + _EPS_T))
        k1 = max(int(np.searchsorted(t, lead + span - _EPS_T)), k0)
    else:  # no overlap: b from a's blend-out start on, as a connection
        k0 = k1 = int(np.searchsorted(t, lead - _EPS_T))
    arr_a = ca.sample_arrays(ca.begin + t[:k1])
    arr_b = cb.sample_arrays(cb.begin + np.maximum(t[k0:] - lead, 0.0))
    info = _Body(cb.motion, sk)
    src = cb.sample_arrays([cb.begin])
    dst = ca.sample_arrays([ca.begin + lead])
    q, d = _alignment(info, dst, src, align, _forward(ca.motion))
    arr_b = _place(sk, arr_b, info.body, q, d)
    if k1 > k0:
        m = k1 - k0
        ov_a = _motion(sk, _slice(arr_a, slice(k0, k1)), ft, "")
        ov_b = _motion(sk, _slice(arr_b, slice(0, m)), ft, "")
        w = smoothstep((t[k0:k1] - lead) / span)
        mix = interpolate(ov_a, ov_b, w)
        mid = PoseArrays(mix.rotations, mix.root_positions, mix.translations, mix.scales)
        out = _cat(sk, [_slice(arr_a, slice(0, k0)), mid, _slice(arr_b, slice(m, None))])
    else:
        out = _cat(sk, [_slice(arr_a, slice(0, k0)), arr_b])
    return _motion(sk, out, ft, _name(ca, cb, "~"))


# ------------------------------------------------------------------------------------------
# find_transition
# ------------------------------------------------------------------------------------------


def _subtree(sk: Skeleton, root: int) -> NDArray[np.int64]:
    """Joint ``root`` and its descendants, in joint order (parents come before children)."""
    inside = np.zeros(len(sk), dtype=bool)
    inside[root] = True
    for j in range(root + 1, len(sk)):
        p = int(sk.parents[j])
        if p >= 0 and inside[p]:
            inside[j] = True
    return np.nonzero(inside)[0]


def _pose_features(m: Motion, info: _Body, velocity_scale: float) -> NDArray[np.float64]:
    """``(F, 6 (J_b + E_b))`` positions of the body's joints (the body joint
    :func:`animkit.body.body_root` and its descendants, ``J_b``) and of the end sites under
    them (``E_b``) in each frame's ground frame (body on the ground plane, facing +Z), and
    their world velocities turned into that frame (times ``velocity_scale`` seconds), divided
    by the body's height. Joints above the body (Bandai's static ``joint_Root``) are left
    out: they say where the body is, not its pose."""
    sk = m.skeleton
    arr = PoseArrays(m.rotations, m.root_positions, m.translations, m.scales)
    g, h = ground_frames(sk, arr, info.body, info.fwd)
    fr = forward_kinematics_arrays(sk, *arr)
    joints = _subtree(sk, info.body)
    pos = fr.positions[:, joints]
    if sk.num_end_sites:
        es = np.isin(sk.end_site_parents, joints)
        if es.any():
            pos = np.concatenate([pos, end_site_positions(sk, fr)[:, es]], axis=1)
    yinv = yaw_quaternions(-h)[:, None]
    local = quat_apply(yinv, pos - g[:, None])
    vel = quat_apply(yinv, np.gradient(pos, m.frame_time, axis=0)) * velocity_scale
    scale = max(sk.height(), 1e-12)
    f = len(m)
    return np.concatenate([local.reshape(f, -1), vel.reshape(f, -1)], axis=1) / scale


_BLOCK_ENTRIES = 1_000_000


def _block_rows(block_rows: Any, w: int, nb: int) -> int:
    if block_rows is None:
        return max(1, _BLOCK_ENTRIES // max(nb, 1) - w)
    if isinstance(block_rows, bool) or not isinstance(block_rows, (int, np.integer)):
        raise MotionError(f"find_transition: block_rows must be an integer, got {block_rows!r}")
    if block_rows < 1:
        raise MotionError(f"find_transition: block_rows must be >= 1, got {block_rows}")
    return int(block_rows)


def _window_costs(
    fa: NDArray[np.float64], fb: NDArray[np.float64], w: int, block: int
) -> tuple[int, int, float]:
    """The ``(i, j, cost)`` of the smallest windowed cost (mean over ``k < w`` of
    ``|fa[i + k] - fb[j + k]|^2``), computed ``block`` window rows at a time: memory
    ``O((block + w) nb)`` instead of ``O(na nb)``; ties go to the first in row-major order,
    as one ``argmin`` over the full matrix; the returned cost is recomputed from the
    feature differences at that pair."""
    na, nb = len(fa) - w + 1, len(fb) - w + 1
    sb = np.einsum("ij,ij->i", fb, fb)
    best = (0, 0, math.inf)
    for r0 in range(0, na, block):
        r1 = min(r0 + block, na)
        sub = fa[r0 : r1 + w - 1]
        d = sub @ fb.T  # |x - y|^2 = |x|^2 + |y|^2 - 2 x.y, in place
        d *= -2.0
        d += np.einsum("ij,ij->i", sub, sub)[:, None]
        d += sb[None, :]
        np.maximum(d, 0.0, out=d)
        m = r1 - r0
        cost = np.array(d[:m, :nb])
        for k in range(1, w):
            cost += d[k : k + m, k : k + nb]
        cost /= w
        i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
        c = float(cost[i, j])
        if c < best[2]:
            best = (int(i) + r0, int(j), c)
    # the cost at the chosen pair from the differences themselves: no cancellation, and the
    # same whatever the block size (the matrix products round differently per block shape)
    i, j = best[0], best[1]
    diff = fa[i : i + w] - fb[j : j + w]
    return i, j, float(np.einsum("ij,ij->", diff, diff) / w)


def _frames_of(c: Clip) -> tuple[Motion, int]:
    """The motion's frames within the clip's range, and the index of the first."""
    m = c.motion
    ft = m.frame_time
    i0 = math.ceil(c.begin / ft - 1e-6)
    i1 = math.floor(c.end / ft + 1e-6)
    return m[i0 : i1 + 1], i0


def find_transition(
    a: Motion | Clip,
    b: Motion | Clip,
    *,
    window: float = 0.2,
    velocity_scale: float = 0.1,
    block_rows: int | None = None,
) -> tuple[int, int, float]:
    """The best transition pair ``(frame_a, frame_b, cost)`` by windowed pose distance.

    As in motion graphs (Kovar, Gleicher and Pighin 2002; Arikan and Forsyth 2002): every
    frame's body points (the body joint :func:`animkit.body.body_root`, its descendants and
    the end sites on them; joints above the body, such as Bandai's static ``joint_Root``,
    are left out) are taken in its own ground frame (the body on the ground plane, facing
    +Z; so the distance ignores where the body is and which way it faces: it is invariant
    under a turn about +Y and a move on the ground) together with their velocities turned
    into that frame (scaled by ``velocity_scale`` seconds), all divided by the body's height.
    The cost of the pair ``(i, j)`` is the mean over the window's ``W`` frames of the squared
    feature distance between ``a[i + k]`` and ``b[j + k]``, ``k = 0 .. W-1``: the distances
    come from batched array products, a block of rows at a time, and the windows are summed
    along the diagonals.

    Args:
        a, b: Motions or :class:`Clip` (their used ranges).
        window: seconds (``W = round(window / a.frame_time) + 1`` frames, at least 1).
        velocity_scale: seconds that weigh velocities against positions.
        block_rows: window rows of the cost matrix computed at a time (default: about
            1 million cost entries per block, ~8 MB per array); the result does not depend
            on it, the memory is ``O((block_rows + W) nb)``, not ``O(na nb)``.

    Returns:
        ``frame_a``, ``frame_b`` (frame indices of ``a.motion`` / ``b.motion``: a's frames
        from ``frame_a`` on match b's from ``frame_b`` on) and the cost (dimensionless).

    Raises:
        MotionError: different skeletons, a window longer than a range, NaN arguments.
    """
    ca, cb = _pair(a, b, "find_transition")
    win = _finite(window, "find_transition: window")
    vs = _finite(velocity_scale, "find_transition: velocity_scale")
    if win < 0 or vs < 0:
        raise MotionError("find_transition: window and velocity_scale must be >= 0")
    ma, ia = _frames_of(ca)
    mb, ib = _frames_of(cb)
    ft = ma.frame_time
    fb_time = mb.frame_time
    if abs(fb_time - ft) > 1e-9 * ft:
        nb = _grid_count(mb.duration, ft)
        mb = mb.sample(np.arange(nb) * ft)
    span = min(ma.duration, mb.duration)
    if win > span + 0.5 * ft:
        raise MotionError(
            f"find_transition: window of {win:.6g} s is longer than a ({len(ma)} frames, "
            f"{ma.duration:.6g} s) or b ({len(mb)} frames, {mb.duration:.6g} s)"
        )
    w = max(round(win / ft) + 1, 1)
    if w > len(ma) or w > len(mb):
        raise MotionError(
            f"find_transition: window of {w} frames is longer than a ({len(ma)}) or b "
            f"({len(mb)}) frames"
        )
    fa = _pose_features(ma, _Body(ma), vs)
    fb = _pose_features(mb, _Body(mb), vs)
    i, j, cost = _window_costs(fa, fb, w, _block_rows(block_rows, w, len(fb)))
    jb = round(j * ft / fb_time) if abs(fb_time - ft) > 1e-9 * ft else int(j)
    return i + ia, jb + ib, cost


# ------------------------------------------------------------------------------------------
# inertialization
# ------------------------------------------------------------------------------------------


def spring_decay(x0: ArrayLike, v0: ArrayLike, t: ArrayLike, halflife: float) -> NDArray:
    """The critically damped spring towards 0 in halflife form:
    ``x(t) = (x0 + (v0 + y x0) t) exp(-y t)``, ``y = 2 ln 2 / halflife``.

    Derivation: ``x'' = -k x - c x'`` with critical damping ``c^2 = 4 k`` has the double root
    ``-y`` (``y = c / 2``), so ``x = (A + B t) e^{-y t}``; ``x(0) = x0`` gives ``A = x0`` and
    ``x'(0) = B - y A = v0`` gives ``B = v0 + y x0``. The halflife form (Holden's "Spring-It-On")
    sets the damping ``c = 4 ln 2 / halflife``: the envelope ``e^{-y t}`` then falls by a
    factor 4 per halflife; with ``v0 = 0`` the offset is ``(1 + y t) e^{-y t}`` of its start
    (0.60 after one halflife, below 1% after 4.79 halflives). ``t`` broadcasts against
    ``x0``/``v0`` (put the time axis first)."""
    y = 2.0 * math.log(2.0) / halflife
    t = np.asarray(t, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    v0 = np.asarray(v0, dtype=np.float64)
    return (x0 + (v0 + y * x0) * t) * np.exp(-y * t)


def polynomial_decay(x0: ArrayLike, v0: ArrayLike, t: ArrayLike, duration: float) -> NDArray:
    """Bollo's quintic inertialization per component: ``x(t)`` with ``x(0) = x0``,
    ``x'(0) = v0``, the start acceleration ``a0 = (-8 v0 T - 20 x0) / T^2`` (Bollo's choice,
    no jerk at the start) and ``x = x' = x'' = 0`` at ``t = T = duration``, 0 afterwards.
    (Bollo's overshoot clamp ``T = min(T, -5 x0 / v0)`` is not applied, so the velocity stays
    continuous in every component.)"""
    T = float(duration)
    t = np.asarray(t, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    v0 = np.asarray(v0, dtype=np.float64)
    if T <= 0:
        return np.zeros(np.broadcast_shapes(t.shape, x0.shape))
    # Bollo's quintic factors as (1 - s)^4 (x0 (1 + 4 s) + v0 t), s = t / T: no powers of T
    # (no overflow for a long duration) and the zeros at s = 1 exact
    tc = np.minimum(t, T)
    s = tc / T
    x = (1.0 - s) ** 4 * (x0 * (1.0 + 4.0 * s) + v0 * tc)
    return np.where(t < T, x, 0.0)


def _spring_rows(x0: ArrayLike, v0: ArrayLike, what: str) -> tuple[NDArray, NDArray]:
    x = np.asarray(x0, dtype=np.float64)
    v = np.asarray(v0, dtype=np.float64)
    if x.shape != v.shape:
        raise MotionError(f"{what}: x0 {x.shape} and v0 {v.shape} must have the same shape")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise MotionError(f"{what}: x0 and v0 must be finite")
    if x.ndim == 0:
        x, v = x.reshape(1, 1), v.reshape(1, 1)
    elif x.ndim == 1:
        x, v = x[:, None], v[:, None]
    else:
        x, v = x.reshape(-1, x.shape[-1]), v.reshape(-1, v.shape[-1])
    return x, v


def _spring_envelope(a_: NDArray, b_: NDArray, u: float) -> NDArray:
    """Per row, ``max over s >= u`` of ``|A + B s| e^{-s}`` (``(R, D)`` rows ``A``, ``B``;
    the spring ``x(t) = (x0 + (v0 + y x0) t) e^{-y t}`` is this with ``s = y t``, ``A = x0``,
    ``B = x0 + v0 / y``). ``|A + B s|^2 e^{-2s} = (a + 2 b s + c s^2) e^{-2s}`` has its
    critical points at the roots of ``c s^2 + (2 b - c) s + (a - b) = 0`` (at most two), so
    the maximum is at ``u`` or at a root after it."""
    a = np.einsum("ij,ij->i", a_, a_)
    b = np.einsum("ij,ij->i", a_, b_)
    c = np.einsum("ij,ij->i", b_, b_)

    def g(s: NDArray) -> NDArray:
        return np.sqrt(np.maximum(a + 2.0 * b * s + c * s * s, 0.0)) * np.exp(-s)

    best = g(np.full_like(a, u))
    qa, qb, qc = c, 2.0 * b - c, a - b
    disc = qb * qb - 4.0 * qa * qc
    ok = (qa > 0) & (disc >= 0)
    sq = np.sqrt(np.where(ok, disc, 0.0))
    den = np.where(ok, 2.0 * qa, 1.0)
    for r in ((-qb - sq) / den, (-qb + sq) / den):
        use = ok & (r > u)
        best = np.where(use, np.maximum(best, g(np.where(use, r, u))), best)
    return best


class _Settle:
    """The offset envelope of a set of spring offsets, in groups of rows (each group its
    own units: rotation vectors, positions). ``remaining(t)``: the largest, over groups, of
    ``max over rows and t' >= t of |x(t')|`` divided by that group's peak ``max over rows
    and t' >= 0``; non-increasing from 1 at ``t = 0`` to 0."""

    __slots__ = ("groups", "y")

    def __init__(self, groups: list[tuple[NDArray, NDArray]], halflife: float) -> None:
        self.y = 2.0 * math.log(2.0) / halflife
        self.groups = []
        for x, v in groups:
            if x.size == 0:
                continue
            a_, b_ = x, x + v / self.y
            peak = float(_spring_envelope(a_, b_, 0.0).max())
            if peak > 0:
                self.groups.append((a_, b_, peak))

    def remaining(self, t: float) -> float:
        u = max(t, 0.0) * self.y
        return max(
            (float(_spring_envelope(a_, b_, u).max()) / pk for a_, b_, pk in self.groups),
            default=0.0,
        )

    def settle_time(self, fraction: float) -> float:
        if not self.groups:
            return 0.0
        lo, hi = 0.0, 1.0 / self.y
        while self.remaining(hi) > fraction:  # the envelope falls at least like u^1 e^-u
            lo, hi = hi, 2.0 * hi
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.remaining(mid) > fraction:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-13 * hi:
                break
        return hi


def spring_settle_time(
    halflife: float,
    fraction: float = 0.01,
    *,
    x0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
) -> float:
    """Seconds after which the critically damped spring's offset (:func:`spring_decay`,
    ``y = 2 ln 2 / halflife``) stays below ``fraction`` of its reference, for good.

    * Without ``x0``/``v0``: the offset with no start velocity, ``(1 + y t) e^{-y t}`` of
      its start (Newton's method on ``u = y t``; 4.79 halflives for 1%).
    * With ``x0`` and ``v0`` (the same shape: ``(J, D)`` one ``D``-vector per joint, e.g.
      rotation vectors ``(J, 3)``; ``(J,)`` scalars): the velocity counts, and an offset that
      overshoots (a joint starting near 0 with a large rate) is covered. The reference is
      the largest offset magnitude any joint reaches, ``R = max_j max_{t >= 0} |x_j(t)|``
      (the peak, not the start); the time returned is the smallest ``T`` with
      ``|x_j(t)| <= fraction * R`` for every joint ``j`` and every ``t >= T``. Exact (the
      peaks of ``|A + B t| e^{-y t}`` are roots of a quadratic), then bisection to 1e-13
      relative. 0 when every offset is 0.

    Raises:
        MotionError: ``halflife`` not > 0, ``fraction`` not in (0, 1), ``x0``/``v0`` of
            different shapes or not finite.
    """
    hl = _finite(halflife, "spring_settle_time: halflife")
    if hl <= 0:
        raise MotionError(f"spring_settle_time: halflife must be > 0, got {hl}")
    fr = float(fraction)
    if not 0.0 < fr < 1.0:
        raise MotionError(f"spring_settle_time: fraction must be in (0, 1), got {fraction!r}")
    if x0 is not None or v0 is not None:
        if x0 is None or v0 is None:
            raise MotionError("spring_settle_time: give both x0 and v0 (or neither)")
        x, v = _spring_rows(x0, v0, "spring_settle_time")
        return _Settle([(x, v)], hl).settle_time(fr)
    y = 2.0 * math.log(2.0) / hl
    u = 1.0 - math.log(fr) + math.log(1.0 - math.log(fr))  # a start above the root
    for _ in range(50):
        f = math.log1p(u) - u - math.log(fr)
        u_new = u - f / (1.0 / (1.0 + u) - 1.0)
        if abs(u_new - u) < 1e-13:
            u = u_new
            break
        u = u_new
    return u / y


_SETTLE_FRACTION = 0.01


def _inertial_envelope(offsets: tuple, halflife: float) -> _Settle:
    """The settle envelope of inertialization offsets ``(x_rot, v_rot, x_root, v_root, x_tr,
    v_tr)``: rotation vectors per joint (radians) one group, the root position and the
    translations (the motion's units) the other."""
    x_rot, v_rot, x_root, v_root, x_tr, v_tr = offsets[:6]
    xp, vp = np.asarray(x_root).reshape(1, 3), np.asarray(v_root).reshape(1, 3)
    if x_tr is not None:
        xp = np.concatenate([xp, np.asarray(x_tr).reshape(-1, 3)])
        vp = np.concatenate([vp, np.asarray(v_tr).reshape(-1, 3)])
    return _Settle(
        [(np.asarray(x_rot).reshape(-1, 3), np.asarray(v_rot).reshape(-1, 3)), (xp, vp)],
        halflife,
    )


def _local_offsets(pa: PoseArrays, pb: PoseArrays, ft: float, tr: bool):
    """Offsets (a - b) at the switch and their rates: rotations as rotation vectors
    ``log(qa qb^-1)`` per joint, root position, translations; ``pa``/``pb`` hold two frames
    (a: the switch and one frame before; b: the switch and one after)."""
    qa1, qa0 = pa.rotations[1], pa.rotations[0]
    qb0, qb1 = pb.rotations[0], pb.rotations[1]
    x_rot = quat_to_rotvec(quat_mul(qa1, quat_conjugate(qb0)))
    wa = quat_to_rotvec(quat_mul(qa1, quat_conjugate(qa0))) / ft
    wb = quat_to_rotvec(quat_mul(qb1, quat_conjugate(qb0))) / ft
    x_root = pa.root_positions[1] - pb.root_positions[0]
    v_root = (pa.root_positions[1] - pa.root_positions[0]) / ft - (
        pb.root_positions[1] - pb.root_positions[0]
    ) / ft
    x_tr = v_tr = None
    if tr:
        ta, tb = pa.translations, pb.translations
        x_tr = ta[1] - tb[0]
        v_tr = (ta[1] - ta[0]) / ft - (tb[1] - tb[0]) / ft
    return (x_rot, wa - wb, x_root, v_root, x_tr, v_tr, wa)


def inertialize(
    a: Motion | Clip,
    b: Motion | Clip,
    *,
    at: float | None = None,
    halflife: float = 0.1,
    method: Method = "spring",
    duration: float | None = None,
    align: Align = "facing",
) -> Motion:
    """Switch from a to b at once at a's time ``at`` and decay the difference.

    b is aligned (as :func:`connect`) so that its begin lands on a's pose at ``at`` (default:
    a's blend-out start for a :class:`Clip`, a's end for a Motion); the result is a up to
    ``at``, then b. At the switch the offset ``a - b`` is taken per joint (rotations as the
    rotation vector of ``qa qb^-1``, root position, animated translations) with its rate
    from one-frame finite differences, and added to b, decaying:

    * ``"spring"``: :func:`spring_decay` (critically damped, ``halflife`` seconds): every
      joint's rotation offset stays below 1% of the largest one any joint reaches (its peak,
      start velocity included) after :func:`spring_settle_time` with that switch's ``x0``
      and ``v0`` (4.79 halflives when every rate is 0; later when a joint overshoots);
    * ``"polynomial"``: :func:`polynomial_decay` (Bollo's quintic), zero at ``duration``
      (default 0.3 s);
    * ``"dead_blending"``: a extrapolated from ``at`` with its last velocities (angular and
      linear; the velocity itself decays with ``halflife``) and crossfaded into b with
      :func:`smoothstep` over ``duration`` (default 0.3 s).

    The first frame at the switch equals a's pose there and the velocity carries on; the
    switch is on a's frame grid (``at`` rounded to the nearest frame after a's begin).

    Raises:
        MotionError: different skeletons, a or b with fewer than two frames, ``at`` outside
            a's range or NaN, ``halflife`` or ``duration`` not positive, ``duration`` longer
            than b (``"polynomial"``, ``"dead_blending"``), an unknown method or alignment.
    """
    ca, cb = _pair(a, b, "inertialize")
    _check_align(align, ca.skeleton)
    if method not in ("spring", "polynomial", "dead_blending"):
        raise MotionError(
            f"inertialize: method must be 'spring', 'polynomial' or 'dead_blending', got {method!r}"
        )
    hl = _finite(halflife, "inertialize: halflife")
    if hl <= 0:
        raise MotionError(f"inertialize: halflife must be > 0, got {hl}")
    dur = _DEFAULT_FADE if duration is None else _finite(duration, "inertialize: duration")
    if dur <= 0:
        raise MotionError(f"inertialize: duration must be > 0, got {dur}")
    if method != "spring" and dur > cb.duration + 1e-9:
        raise MotionError(
            f"inertialize: duration {dur:.6g} s is longer than b ({cb.duration:.6g} s): the "
            f"{method} decay must end within b"
        )
    if at is None:
        t_at = ca.blend_out if isinstance(a, Clip) else ca.end
    else:
        t_at = _finite(at, "inertialize: at")
        if not ca.begin - 1e-9 <= t_at <= ca.end + 1e-9:
            raise MotionError(
                f"inertialize: at = {t_at} s is outside a's range [{ca.begin}, {ca.end}]"
            )
    sk = ca.skeleton
    ft = ca.motion.frame_time
    lead = round((t_at - ca.begin) / ft) * ft  # the switch on a's frame grid
    t_at = ca.begin + lead
    n = _grid_count(lead + cb.duration, ft)
    t = np.arange(n) * ft
    k0 = int(np.searchsorted(t, lead - _EPS_T))  # first frame of b
    arr_a = ca.sample_arrays(ca.begin + t[:k0])
    s = t[k0:] - lead  # seconds since the switch (>= 0)
    arr_b = cb.sample_arrays(cb.begin + s)
    info = _Body(cb.motion, sk)
    # the two poses either side of the switch (unclamped a: its own motion's frames)
    pa = ca.motion.sample_arrays([max(t_at - ft, 0.0), t_at], "clamp")
    pb = cb.sample_arrays([cb.begin, cb.begin + ft])
    tf = _forward(ca.motion)
    q, d = _alignment(info, _slice(pa, slice(1, 2)), _slice(pb, slice(0, 1)), align, tf)
    arr_b = _place(sk, arr_b, info.body, q, d)
    pb = _place(sk, pb, info.body, q, d)
    tr = any(x.translations is not None for x in (arr_a, arr_b, pa, pb))
    sc = any(x.scales is not None for x in (arr_a, arr_b))
    pa = _full_arrays(sk, pa, 2, tr, False)
    pb = _full_arrays(sk, pb, 2, tr, False)
    arr_b = _full_arrays(sk, arr_b, len(s), tr, sc)
    x_rot, v_rot, x_root, v_root, x_tr, v_tr, wa = _local_offsets(pa, pb, ft, tr)
    # frames after the decay are b's own: the spring's factor is below 2^-120 after 60
    # halflives; the polynomial and the dead blend end at ``duration``
    cut = 60.0 * hl if method == "spring" else dur
    nw = int(np.searchsorted(s, cut, side="right"))
    rest = _slice(arr_b, slice(nw, None))
    arr_b = _slice(arr_b, slice(0, nw))
    s = s[:nw]
    if method == "dead_blending":
        lam = math.log(2.0) / hl
        ext = (1.0 - np.exp(-lam * s)) / lam  # integral of the decaying velocity
        e_rot = quat_mul(quat_from_rotvec(wa[None] * ext[:, None, None]), pa.rotations[1][None])
        va = (pa.root_positions[1] - pa.root_positions[0]) / ft
        e_root = pa.root_positions[1] + va * ext[:, None]
        e_tr = None
        if tr:
            vt = (pa.translations[1] - pa.translations[0]) / ft
            e_tr = pa.translations[1] + vt * ext[:, None, None]
        e_sc = None if arr_b.scales is None else arr_b.scales
        ext_m = _motion(sk, PoseArrays(e_rot, e_root, e_tr, e_sc), ft, "")
        b_m = _motion(sk, arr_b, ft, "")
        mix = interpolate(ext_m, b_m, smoothstep(s / dur))
        part_b = PoseArrays(mix.rotations, mix.root_positions, mix.translations, mix.scales)
    else:
        if method == "spring":
            dec = lambda x0, v0, tt: spring_decay(x0, v0, tt, hl)  # noqa: E731
        else:
            dec = lambda x0, v0, tt: polynomial_decay(x0, v0, tt, dur)  # noqa: E731
        off_rot = dec(x_rot[None], v_rot[None], s[:, None, None])
        rot = quat_mul(quat_from_rotvec(off_rot), arr_b.rotations)
        root = arr_b.root_positions + dec(x_root[None], v_root[None], s[:, None])
        trn = None
        if tr:
            trn = arr_b.translations + dec(x_tr[None], v_tr[None], s[:, None, None])
        part_b = PoseArrays(rot, root, trn, arr_b.scales)
    out = _cat(sk, [arr_a, part_b, rest])
    return _motion(sk, out, ft, _name(ca, cb, ">"))


# ------------------------------------------------------------------------------------------
# Sequencer
# ------------------------------------------------------------------------------------------

_MODES = ("transition", "connection", "inertialization")
_MAX_STEP = 1e7  # seconds (about 116 days): the longest single Sequencer.step


class _Playing:
    """One clip placed in the stream: its clip index, placement and stream time of begin."""

    __slots__ = ("clip", "d", "index", "q", "start")

    def __init__(self, index: int, clip: Clip, q: NDArray, d: NDArray, start: float) -> None:
        self.index, self.clip, self.q, self.d, self.start = index, clip, q, d, start


class Sequencer:
    """A stream of clips: play one, then the queued one (or the same again), joined by a
    crossfade (``"transition"``), a plain connection (``"connection"``) or inertialization
    (``"inertialization"``).

    The stream has no seek: :meth:`step` advances it by ``dt`` seconds and returns the
    posture now. Each next clip is aligned (``align``: ``"facing"``, ``"foot"`` (the planted
    foot at each junction) or ``"segment:<name>"``) on the stream's pose where it starts, so a
    walk carries on.

    * transition: a clip's blend-out start is where the next clip's begin lands; the two are
      blended over ``min(a's blend-out, b's blend-in)`` with a smoothstep weight.
    * connection: the next clip starts at the previous one's end, no blend.
    * inertialization: the next clip starts at the previous one's blend-out start; the pose
      offset then decays with the critically damped spring (``halflife``).

    Visible state (for callers and the viewer):

    * ``state``: ``"previous"`` while the first clip plays alone, ``"transition"`` while two
      clips are blended (or an inertialization offset decays: until every joint's offset
      stays below 1% of the largest peak offset, as :func:`spring_settle_time` with the
      switch's offsets and rates; rotations and positions each against their own peak),
      ``"next"`` while the clip that came in plays alone (until its own switch);
    * ``previous`` (the clip left at the last switch, or None), ``current`` (the clip whose
      time runs: the incoming one during a transition), ``pending`` (the queued clip that comes
      next, or None: then ``current`` repeats), ``weight`` (the incoming clip's weight: 0 in
      ``"previous"``, ramping in ``"transition"``, 1 in ``"next"``; for inertialization
      ``1 - r(t)``, ``r(t)`` the largest offset still to come over the peak, so it rises
      monotonically from 0 and is 0.99 where the state leaves ``"transition"``),
      ``clip_time`` (seconds since ``current``'s begin), ``time`` (stream seconds);
    * :meth:`timeline`: ``(clip index, start, end, blend_in, blend_out)`` in stream time for
      the previous, current and upcoming clips.

    Clips may be :class:`Clip` or Motions (a Motion becomes ``Clip(motion)``); all on one
    skeleton.
    """

    MAX_STEP: float = _MAX_STEP
    """The longest ``dt`` one :meth:`step` accepts (1e7 seconds, about 116 days)."""

    def __init__(
        self,
        clips: Sequence[Clip | Motion],
        *,
        mode: str = "transition",
        align: Align = "facing",
        halflife: float = 0.1,
        start: int = 0,
    ) -> None:
        cl = [_as_clip(c, f"Sequencer clips[{i}]") for i, c in enumerate(clips)]
        if not cl:
            raise MotionError("Sequencer needs at least one clip")
        for i, c in enumerate(cl[1:], 1):
            _check_skeletons(cl[0].skeleton, c.skeleton, f"Sequencer clips[{i}]")
        if mode not in _MODES:
            raise MotionError(f"Sequencer mode must be one of {_MODES}, got {mode!r}")
        _check_align(align, cl[0].skeleton)
        hl = _finite(halflife, "Sequencer halflife")
        if hl <= 0:
            raise MotionError(f"Sequencer halflife must be > 0, got {hl}")
        self._clips = cl
        self._mode = mode
        self._align = align
        self._halflife = hl
        self._envelope: _Settle | None = None  # the inertialization offset's envelope
        self._sk = cl[0].skeleton
        self._info = [_Body(c.motion, cl[0].skeleton) for c in cl]  # per instance, no global cache
        self._queue: list[int] = []
        self._time = 0.0
        i = self._check_index(start, "start")
        ident = np.array([1.0, 0.0, 0.0, 0.0])
        self._cur = _Playing(i, cl[i], ident, np.zeros(3), 0.0)
        self._prev: _Playing | None = None
        self._state = "previous"
        self._span = 0.0  # length of the current transition (s)
        self._switch = 0.0  # stream time of the last switch
        self._inert: tuple | None = None  # offsets for inertialization

    # ------------------------------------------------------------ queue

    def _check_index(self, i: Any, what: str) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise MotionError(f"Sequencer {what} must be a clip index, got {i!r}")
        if not 0 <= int(i) < len(self._clips):
            raise MotionError(f"Sequencer {what} = {i} out of range for {len(self._clips)} clips")
        return int(i)

    def queue(self, i: int) -> None:
        """Queue clip ``i`` (index into ``clips``) to play after the pending ones."""
        self._queue.append(self._check_index(i, "queue index"))

    def next(self) -> int:
        """Queue the next clip in cycle (after the last queued one, else after the current)
        and return its index."""
        last = self._queue[-1] if self._queue else self._cur.index
        i = (last + 1) % len(self._clips)
        self._queue.append(i)
        return i

    # ------------------------------------------------------------ state

    @property
    def clips(self) -> list[Clip]:
        return list(self._clips)

    @property
    def mode(self) -> str:
        return self._mode

    @mode.setter
    def mode(self, value: str) -> None:
        if value not in _MODES:
            raise MotionError(f"Sequencer mode must be one of {_MODES}, got {value!r}")
        self._mode = value

    @property
    def time(self) -> float:
        """Stream time (seconds since the start)."""
        return self._time

    @property
    def state(self) -> str:
        """``"previous"``, ``"transition"`` or ``"next"`` (class doc)."""
        return self._state

    @property
    def previous(self) -> Clip | None:
        return None if self._prev is None else self._prev.clip

    @property
    def current(self) -> Clip:
        return self._cur.clip

    @property
    def current_index(self) -> int:
        return self._cur.index

    @property
    def pending(self) -> Clip | None:
        """The queued clip that comes next (None: the current one repeats)."""
        return self._clips[self._queue[0]] if self._queue else None

    @property
    def queued(self) -> list[int]:
        return list(self._queue)

    @property
    def clip_time(self) -> float:
        """Seconds since the current clip's begin."""
        return self._time - self._cur.start

    @property
    def weight(self) -> float:
        """The incoming clip's blend weight now (0 before any switch, 1 after a transition)."""
        if self._state == "previous":
            return 0.0
        if self._state == "next":
            return 1.0
        e = self._time - self._switch
        if self._envelope is not None:
            return float(min(max(1.0 - self._envelope.remaining(e), 0.0), 1.0))
        if self._inert is not None:  # no offset at all
            return 1.0
        return float(smoothstep(e / self._span)) if self._span > 0 else 1.0

    def _lead(self, c: Clip) -> float:
        """Stream seconds from a clip's begin to its switch."""
        return c.duration if self._mode == "connection" else c.blend_out - c.begin

    def timeline(self) -> list[tuple[int, float, float, float, float]]:
        """``(clip index, start, end, blend_in, blend_out)`` in stream seconds for the
        previous (if any), current and upcoming clip: the tracks a viewer draws."""
        out = []
        for p in (self._prev, self._cur):
            if p is not None:
                c = p.clip
                out.append(
                    (
                        p.index,
                        p.start,
                        p.start + c.duration,
                        p.start + c.blend_in - c.begin,
                        p.start + c.blend_out - c.begin,
                    )
                )
        nxt = self._queue[0] if self._queue else self._cur.index
        c = self._clips[nxt]
        s = self._cur.start + self._lead(self._cur.clip)
        out.append((nxt, s, s + c.duration, s + c.blend_in - c.begin, s + c.blend_out - c.begin))
        return out

    # ------------------------------------------------------------ stepping

    def _pose(self, p: _Playing, local_t: ArrayLike) -> PoseArrays:
        c = p.clip
        arr = c.sample_arrays(c.begin + np.atleast_1d(np.asarray(local_t, dtype=np.float64)))
        return _place(self._sk, arr, self._info[p.index].body, p.q, p.d)

    def _do_switch(self) -> None:
        """Start the next clip at the current one's switch point."""
        cur = self._cur
        lead = self._lead(cur.clip)
        i = self._queue.pop(0) if self._queue else cur.index
        nxt = self._clips[i]
        at = self._pose(cur, [lead])
        src = nxt.sample_arrays([nxt.begin])
        q, d = _alignment(self._info[i], at, src, self._align, self._info[cur.index].fwd)
        self._prev = cur
        self._cur = _Playing(i, nxt, q, d, cur.start + lead)
        self._switch = self._cur.start
        self._inert = None
        self._envelope = None
        if self._mode == "connection":
            self._state = "next"
            self._span = 0.0
        elif self._mode == "transition":
            self._state = "transition"
            self._span = min(cur.clip.end - cur.clip.blend_out, nxt.blend_in - nxt.begin)
        else:
            ft = min(cur.clip.motion.frame_time, nxt.motion.frame_time)
            pa = self._pose(cur, [lead - ft, lead])
            pb = self._pose(self._cur, [0.0, ft])
            tr = pa.translations is not None or pb.translations is not None
            pa = _full_arrays(self._sk, pa, 2, tr, False)
            pb = _full_arrays(self._sk, pb, 2, tr, False)
            self._inert = _local_offsets(pa, pb, ft, tr)[:6]
            self._envelope = _inertial_envelope(self._inert, self._halflife)
            self._state = "transition"
            self._span = self._envelope.settle_time(_SETTLE_FRACTION)

    def _skip_repeats(self) -> None:
        """With nothing queued, jump over whole repeats of the current clip that are due,
        leaving the last two switches to :meth:`_do_switch` (so ``previous``, the state and
        an inertialization offset are set as usual). Each repeat places the clip by the same
        rigid transform ``D`` relative to the previous placement (the alignments are
        equivariant: ``P_{n+1} = P_n o D``), so ``K`` repeats are ``P o D^K``, by squaring
        (``O(log K)`` quaternion products)."""
        cur = self._cur
        lead = self._lead(cur.clip)
        if self._queue or lead <= 0:
            return
        k = math.floor((self._time - cur.start) / lead) - 2
        if k < 1:
            return
        info = self._info[cur.index]
        ident = np.array([1.0, 0.0, 0.0, 0.0])
        c = cur.clip
        at = c.sample_arrays([c.begin + lead])
        src = c.sample_arrays([c.begin])
        rq, rt = _alignment(info, at, src, self._align, info.fwd)
        # (q, d) o (r, t) = (q r, q t + d); D^k by binary powers
        pq, pd = np.array(cur.q, dtype=np.float64), np.array(cur.d, dtype=np.float64)
        bq, bt = np.asarray(rq, dtype=np.float64), np.asarray(rt, dtype=np.float64)
        acc_q, acc_t = ident, np.zeros(3)
        n = k
        while n:
            if n & 1:
                acc_q, acc_t = quat_mul(acc_q, bq), quat_apply(acc_q, bt) + acc_t
            bq, bt = quat_mul(bq, bq), quat_apply(bq, bt) + bt
            n >>= 1
        acc_q = acc_q / np.linalg.norm(acc_q)
        q = quat_mul(pq, acc_q)
        self._cur = _Playing(
            cur.index, c, q / np.linalg.norm(q), quat_apply(pq, acc_t) + pd, cur.start + k * lead
        )

    def step(self, dt: float) -> Posture:
        """Advance the stream by ``dt`` seconds and return the posture.

        ``dt`` must be finite, ``>= 0`` and at most :attr:`MAX_STEP` (1e7 s, about 116 days); a
        long ``dt`` skips whole repeats of the current clip at once (the cost does not grow
        with ``dt``), the queued clips each still play their part.

        Raises:
            MotionError: ``dt`` NaN, infinite, negative or above :attr:`MAX_STEP`.
        """
        dt = _finite(dt, "Sequencer.step: dt")
        if dt < 0:
            raise MotionError(f"Sequencer.step: dt must be >= 0, got {dt}")
        if dt > self.MAX_STEP:
            raise MotionError(
                f"Sequencer.step: dt = {dt:.6g} s is above the maximum step of "
                f"{self.MAX_STEP:.0f} s (Sequencer.MAX_STEP)"
            )
        self._time += dt
        # switches due by now (several for a long dt): the queued clips one by one, then the
        # repeats of the last one skipped in O(log) (at most three switches after that)
        while True:
            if self._state == "transition" and self._time - self._switch >= self._span:
                self._state = "next"  # an inertialization offset keeps decaying
            lead = self._lead(self._cur.clip)
            if self._time - self._cur.start >= lead and lead > 0:
                self._skip_repeats()
                self._do_switch()
                continue
            break
        return self.posture()

    def posture(self) -> Posture:
        """The posture at the current stream time."""
        local = self._time - self._cur.start
        arr = self._pose(self._cur, [local])
        e = self._time - self._switch
        if self._inert is not None:
            x_rot, v_rot, x_root, v_root, x_tr, v_tr = self._inert
            hl = self._halflife
            rot = quat_mul(quat_from_rotvec(spring_decay(x_rot, v_rot, e, hl)), arr.rotations)
            root = arr.root_positions + spring_decay(x_root, v_root, e, hl)
            trn = arr.translations
            if x_tr is not None:
                trn = _full_arrays(self._sk, arr, 1, True, False).translations
                trn = trn + spring_decay(x_tr, v_tr, e, hl)
            arr = PoseArrays(rot, root, trn, arr.scales)
        elif self._state == "transition" and self._prev is not None:
            p = self._prev
            pa = self._pose(p, [self._time - p.start])
            w = float(smoothstep(e / self._span)) if self._span > 0 else 1.0
            pa_p = Posture(self._sk, pa.rotations[0], pa.root_positions[0], *_tail(pa))
            pb_p = Posture(self._sk, arr.rotations[0], arr.root_positions[0], *_tail(arr))
            return interpolate(pa_p, pb_p, w)
        return Posture(self._sk, arr.rotations[0], arr.root_positions[0], *_tail(arr))

    def __repr__(self) -> str:
        return (
            f"<Sequencer {self._mode}: {len(self._clips)} clips, t={self._time:.3f} s, "
            f"state {self._state}, current {self._cur.index}>"
        )


def _tail(arr: PoseArrays) -> tuple[NDArray | None, NDArray | None]:
    return (
        None if arr.translations is None else arr.translations[0],
        None if arr.scales is None else arr.scales[0],
    )
