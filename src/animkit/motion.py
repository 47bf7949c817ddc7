"""Postures and motions: per-frame state that references an immutable :class:`Skeleton`.

* :class:`Posture`: one pose: root position, root orientation and a rotation per joint.
* :class:`Motion`: postures at a fixed frame interval, stored as arrays (frames x joints).
* :class:`KeyframeMotion`: key postures at key times, with optional per-joint key times,
  sampled by slerp between keys.

Storage (all read-only numpy arrays, float64):

* ``rotations``: ``(F, J, 4)`` unit quaternions (w, x, y, z), local to the parent segment;
  ``rotations[:, 0]`` is the root orientation.
* ``root_positions``: ``(F, 3)`` world position of joint 0 (it replaces the root's offset).
* ``translations``: ``None``, or ``(F, J, 3)`` local translations of every joint, used in place
  of the skeleton's offsets for joints > 0 (skeletons whose files animate joint positions).
* ``scales``: ``None``, or ``(F, J, 3)`` local scale of every segment frame (glTF's ``S``);
  ``None`` means 1.

Time is in seconds. Frame ``i`` of a motion is at ``i * frame_time``; its duration is
``(F - 1) * frame_time``. Sampling between frames slerps rotations and interpolates positions
linearly; ``mode="clamp"`` holds the ends, ``mode="loop"`` wraps time into ``[0, duration)``.
Operations return new objects; nothing modifies its input.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kinematics
from ._arrays import frozen
from .clip import PoseArrays, SampleMode, locate, posture_from_arrays, wrap_times
from .errors import MotionError
from .rotations import (
    quat_conjugate,
    quat_identity,
    quat_mul,
    quat_slerp,
    quat_to_rotvec,
    quat_unroll,
)
from .skeleton import Skeleton

__all__ = [
    "KeyframeMotion",
    "Motion",
    "Posture",
    "SampleMode",
    "Track",
    "catmull_rom_tangents",
    "hermite_arrays",
    "squad_arrays",
]

_UP = 1  # animkit is Y-up


def _frozen(a: ArrayLike, shape: tuple[int, ...], what: str, copy: bool = True) -> NDArray:
    return frozen(a, shape, what, error=MotionError, copy=copy)


def _unit_quats(a: ArrayLike, shape: tuple[int, ...], what: str) -> NDArray:
    arr = _frozen(a, shape, what)
    n = np.sqrt(np.einsum("...i,...i->...", arr, arr))
    if np.any(n < 1e-12):
        bad = np.argwhere(n < 1e-12)[0]
        raise MotionError(f"{what} has a zero quaternion at index {tuple(int(i) for i in bad)}")
    if np.any(np.abs(n - 1.0) > 1e-12):
        arr = arr / n[..., None]
        arr.setflags(write=False)
    return arr


class Posture:
    """One pose of a skeleton.

    Args:
        skeleton: the skeleton it poses.
        rotations: ``(J, 4)`` local joint rotations (w, x, y, z); ``rotations[0]`` is the root
            orientation.
        root_position: ``(3,)`` world position of the root joint.
        translations: optional ``(J, 3)`` local joint translations replacing the offsets of
            joints > 0.
        scales: optional ``(J, 3)`` local scales of the segment frames.
    """

    __slots__ = ("_root_position", "_rotations", "_scales", "_skeleton", "_translations")

    def __init__(
        self,
        skeleton: Skeleton,
        rotations: ArrayLike,
        root_position: ArrayLike,
        translations: ArrayLike | None = None,
        scales: ArrayLike | None = None,
    ) -> None:
        j = len(skeleton)
        self._skeleton = skeleton
        self._rotations = _unit_quats(rotations, (j, 4), "posture rotations")
        self._root_position = _frozen(root_position, (3,), "posture root_position")
        self._translations = (
            None if translations is None else _frozen(translations, (j, 3), "posture translations")
        )
        self._scales = None if scales is None else _frozen(scales, (j, 3), "posture scales")

    @classmethod
    def rest(cls, skeleton: Skeleton) -> Posture:
        """The rest pose: identity rotations, root at its offset."""
        return cls(skeleton, quat_identity(len(skeleton)), skeleton.offsets[0])

    @property
    def skeleton(self) -> Skeleton:
        return self._skeleton

    @property
    def rotations(self) -> NDArray[np.float64]:
        """``(J, 4)`` local rotations, root orientation first."""
        return self._rotations

    @property
    def root_orientation(self) -> NDArray[np.float64]:
        """``(4,)`` root orientation (``rotations[0]``)."""
        return self._rotations[0]

    @property
    def root_position(self) -> NDArray[np.float64]:
        return self._root_position

    @property
    def translations(self) -> NDArray[np.float64] | None:
        return self._translations

    @property
    def scales(self) -> NDArray[np.float64] | None:
        return self._scales

    def local_translations(self) -> NDArray[np.float64]:
        """``(J, 3)`` local translation of every joint (root: its position)."""
        t = np.array(self._skeleton.offsets if self._translations is None else self._translations)
        t[0] = self._root_position
        return t

    def forward_kinematics(self) -> kinematics.SegmentFrames:
        """World frames ``(J, 3, 3)`` and positions ``(J, 3)`` of the segments."""
        return kinematics.forward_kinematics(self)

    def joint_positions(self) -> NDArray[np.float64]:
        """``(J, 3)`` world joint positions."""
        return kinematics.joint_positions_arrays(
            self._skeleton, self._rotations, self._root_position, self._translations, self._scales
        )

    def end_site_positions(self) -> NDArray[np.float64]:
        """``(E, 3)`` world end-site positions."""
        return kinematics.end_site_positions(self._skeleton, self.forward_kinematics())

    def __reduce__(self):
        return (
            Posture,
            (
                self._skeleton,
                self._rotations,
                self._root_position,
                self._translations,
                self._scales,
            ),
        )

    def __repr__(self) -> str:
        return f"<Posture of {self._skeleton!r}>"


class Motion:
    """Postures of one skeleton at a fixed frame interval.

    Args:
        skeleton: the skeleton.
        rotations: ``(F, J, 4)`` local rotations (normalised here).
        root_positions: ``(F, 3)`` world root positions.
        frame_time: seconds between frames (> 0).
        translations: optional ``(F, J, 3)`` local translations of all joints (see module doc).
        scales: optional ``(F, J, 3)`` local scales of the segment frames.
        name: a label (file stem for loaded motions).
        source: provenance kept by loaders (e.g. the BVH channel values, so that writing an
            unmodified motion reproduces the file's Euler angles); derived motions drop it.
    """

    __slots__ = (
        "_frame_time",
        "_name",
        "_root_positions",
        "_rotations",
        "_scales",
        "_skeleton",
        "_source",
        "_translations",
    )

    def __init__(
        self,
        skeleton: Skeleton,
        rotations: ArrayLike,
        root_positions: ArrayLike,
        frame_time: float,
        *,
        translations: ArrayLike | None = None,
        scales: ArrayLike | None = None,
        name: str = "",
        source: Any = None,
    ) -> None:
        if not isinstance(skeleton, Skeleton):
            raise MotionError(f"skeleton must be a Skeleton, got {type(skeleton).__name__}")
        j = len(skeleton)
        rot = np.asarray(rotations)
        if rot.ndim != 3:
            raise MotionError(f"rotations must have shape (frames, {j}, 4), got {rot.shape}")
        f = rot.shape[0]
        try:
            ft = float(frame_time)
        except (TypeError, ValueError):
            raise MotionError(f"frame_time must be a number, got {frame_time!r}") from None
        if not np.isfinite(ft) or ft <= 0:
            raise MotionError(
                f"frame_time must be a positive number of seconds, got {frame_time!r}"
            )
        self._skeleton = skeleton
        self._rotations = _unit_quats(rot, (f, j, 4), "rotations")
        self._root_positions = _frozen(root_positions, (f, 3), "root_positions")
        self._translations = (
            None if translations is None else _frozen(translations, (f, j, 3), "translations")
        )
        self._scales = None if scales is None else _frozen(scales, (f, j, 3), "scales")
        self._frame_time = ft
        self._name = str(name)
        self._source = source

    @classmethod
    def _from_owned(
        cls,
        skeleton: Skeleton,
        rotations: NDArray,
        root_positions: NDArray,
        frame_time: float,
        *,
        translations: NDArray | None = None,
        scales: NDArray | None = None,
        name: str = "",
        source: Any = None,
    ) -> Motion:
        """Internal constructor for arrays the caller has just made and checked (float64,
        right shapes, finite, unit quaternions): they are taken over without a copy."""
        obj = cls.__new__(cls)
        for a in (rotations, root_positions, translations, scales):
            if a is not None:
                a.setflags(write=False)
        obj._scales = scales
        obj._skeleton = skeleton
        obj._rotations = rotations
        obj._root_positions = root_positions
        obj._translations = translations
        obj._frame_time = float(frame_time)
        obj._name = str(name)
        obj._source = source
        return obj

    # ---------------------------------------------------------------- attributes

    @property
    def skeleton(self) -> Skeleton:
        return self._skeleton

    @property
    def rotations(self) -> NDArray[np.float64]:
        """``(F, J, 4)`` local rotations (w, x, y, z)."""
        return self._rotations

    @property
    def root_positions(self) -> NDArray[np.float64]:
        """``(F, 3)`` world root positions."""
        return self._root_positions

    @property
    def root_orientations(self) -> NDArray[np.float64]:
        """``(F, 4)`` root orientations."""
        return self._rotations[:, 0]

    @property
    def translations(self) -> NDArray[np.float64] | None:
        """``None`` or ``(F, J, 3)`` animated local translations."""
        return self._translations

    @property
    def scales(self) -> NDArray[np.float64] | None:
        """``None`` or ``(F, J, 3)`` local scales of the segment frames."""
        return self._scales

    @property
    def frame_time(self) -> float:
        """Seconds between frames."""
        return self._frame_time

    @property
    def start_time(self) -> float:
        """Time of frame 0: always 0 seconds (the clip protocol's start)."""
        return 0.0

    @property
    def fps(self) -> float:
        return 1.0 / self._frame_time

    @property
    def num_frames(self) -> int:
        return self._rotations.shape[0]

    frame_count = num_frames

    def __len__(self) -> int:
        return self._rotations.shape[0]

    @property
    def duration(self) -> float:
        """``(F - 1) * frame_time`` seconds."""
        return max(self.num_frames - 1, 0) * self._frame_time

    @property
    def times(self) -> NDArray[np.float64]:
        """``(F,)`` time of each frame in seconds."""
        return np.arange(self.num_frames) * self._frame_time

    @property
    def name(self) -> str:
        return self._name

    @property
    def source(self) -> Any:
        return self._source

    def local_translations(self) -> NDArray[np.float64]:
        """``(F, J, 3)`` local translation of every joint (root: its position)."""
        if self._translations is not None:
            t = np.array(self._translations)
        else:
            t = np.broadcast_to(
                self._skeleton.offsets, (self.num_frames, len(self._skeleton), 3)
            ).copy()
        t[:, 0] = self._root_positions
        return t

    def replace(self, **changes: Any) -> Motion:
        """A new motion with some of ``skeleton, rotations, root_positions, frame_time,
        translations, scales, name`` replaced (the provenance ``source`` is dropped)."""
        kw = dict(
            skeleton=self._skeleton,
            rotations=self._rotations,
            root_positions=self._root_positions,
            frame_time=self._frame_time,
            translations=self._translations,
            scales=self._scales,
            name=self._name,
        )
        unknown = set(changes) - set(kw)
        if unknown:
            raise MotionError(f"unknown Motion fields: {sorted(unknown)}")
        kw.update(changes)
        return Motion(**kw)

    def __reduce__(self):
        """Pickle (for worker processes) keeping the arrays read-only on the other side."""
        return (
            _rebuild_motion,
            (
                self._skeleton,
                self._rotations,
                self._root_positions,
                self._frame_time,
                self._translations,
                self._scales,
                self._name,
                self._source,
            ),
        )

    def __repr__(self) -> str:
        nm = f" {self._name!r}" if self._name else ""
        return (
            f"<Motion{nm}: {self.num_frames} frames at {self.fps:.6g} fps, "
            f"{len(self._skeleton)} joints>"
        )

    # ---------------------------------------------------------------- postures and sampling

    def posture(self, frame: int) -> Posture:
        """The posture at frame index ``frame`` (negative counts from the end)."""
        f = self.num_frames
        if not -f <= frame < f:
            raise MotionError(f"frame {frame} out of range for a motion of {f} frames")
        tr = None if self._translations is None else self._translations[frame]
        sc = None if self._scales is None else self._scales[frame]
        return Posture(self._skeleton, self._rotations[frame], self._root_positions[frame], tr, sc)

    def sample_arrays(self, times: ArrayLike, mode: SampleMode = "clamp") -> PoseArrays:
        """Poses at ``times`` (seconds, any shape ``(T,)``) as :class:`~animkit.clip.PoseArrays`:
        rotations slerped between the neighbouring frames, positions interpolated linearly.
        ``mode="loop"`` wraps time with period :attr:`duration` (the clip protocol's rule)."""
        t = wrap_times(times, 0.0, self.duration, mode)
        if self.num_frames == 0:
            raise MotionError("cannot sample a motion with no frames")
        i0, i1, a = locate(self.times, t)
        rot = quat_slerp(self._rotations[i0], self._rotations[i1], a[..., None])
        root = self._root_positions[i0] + a[..., None] * (
            self._root_positions[i1] - self._root_positions[i0]
        )
        tr = None
        if self._translations is not None:
            tr = self._translations[i0] + a[..., None, None] * (
                self._translations[i1] - self._translations[i0]
            )
        sc = None
        if self._scales is not None:
            sc = self._scales[i0] + a[..., None, None] * (self._scales[i1] - self._scales[i0])
        return PoseArrays(rot, root, tr, sc)

    def sample(self, times: ArrayLike, mode: SampleMode = "clamp") -> Motion:
        """A motion whose frames are this one sampled at ``times`` (seconds, ``(T,)``, evenly
        spaced: a Motion has one frame interval). Its frame time is their spacing (this
        motion's for a single time). For uneven times use :meth:`sample_arrays`."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        ft = self._frame_time
        if t.size > 1:
            d = np.diff(t)
            ft = float((t[-1] - t[0]) / (t.size - 1))
            if not ft > 0 or not np.allclose(d, ft, rtol=1e-6, atol=1e-9 * max(ft, 1e-300)):
                raise MotionError(
                    "sample(times): times must be increasing and evenly spaced (a Motion has "
                    "one frame interval); use sample_arrays(times) for uneven times"
                )
        rot, root, tr, sc = self.sample_arrays(t, mode)
        return Motion(self._skeleton, rot, root, ft, translations=tr, scales=sc, name=self._name)

    def posture_at(self, t: float, mode: SampleMode = "clamp") -> Posture:
        """The posture at time ``t`` seconds, interpolated between frames."""
        return posture_from_arrays(self._skeleton, self.sample_arrays([float(t)], mode))

    # ---------------------------------------------------------------- editing

    def __getitem__(self, index: slice | int) -> Motion | Posture:
        """``motion[i]`` is a :class:`Posture`; ``motion[a:b:s]`` a motion of those frames
        (frame time multiplied by the step); ``motion[[i, j, ...]]`` (a 1-D integer array) the
        frames picked (frame time kept: for per-frame work such as FK, not for playback)."""
        if isinstance(index, slice):
            start, stop, step = index.indices(self.num_frames)
            if step <= 0:
                raise MotionError("motion slices need a positive step")
            sl = slice(start, stop, step)
            tr = None if self._translations is None else self._translations[sl]
            sc = None if self._scales is None else self._scales[sl]
            return Motion(
                self._skeleton,
                self._rotations[sl],
                self._root_positions[sl],
                self._frame_time * step,
                translations=tr,
                scales=sc,
                name=self._name,
            )
        if isinstance(index, (int, np.integer)):
            return self.posture(int(index))
        idx = np.asarray(index)
        if idx.ndim == 1 and idx.dtype.kind in "iu":
            f = self.num_frames
            if idx.size and (idx.min() < -f or idx.max() >= f):
                raise MotionError(f"frame index out of range for a motion of {f} frames")
            return Motion(
                self._skeleton,
                self._rotations[idx],
                self._root_positions[idx],
                self._frame_time,
                translations=None if self._translations is None else self._translations[idx],
                scales=None if self._scales is None else self._scales[idx],
                name=self._name,
            )
        raise TypeError("motion indices must be integers, slices or 1-D integer arrays")

    def resample(self, fps: float) -> Motion:
        """The same motion at another frame rate (frames per second). The new frames span the
        duration to within half a new frame (``round(duration * fps) + 1`` frames); new frames
        are interpolated. At the motion's own rate (to the precision files write frame times
        in, 1e-4) every frame is kept as it is."""
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise MotionError(f"fps must be positive, got {fps}")
        dt = 1.0 / fps
        if abs(self._frame_time * fps - 1.0) < 1e-4:
            return self.replace(frame_time=dt)
        n = _frame_count(self.duration, dt)
        rot, root, tr, sc = self.sample_arrays(np.arange(n) * dt, "clamp")
        return Motion(self._skeleton, rot, root, dt, translations=tr, scales=sc, name=self._name)

    # ---------------------------------------------------------------- kinematics

    def forward_kinematics(self) -> kinematics.SegmentFrames:
        """World segment frames: rotations ``(F, J, 3, 3)``, positions ``(F, J, 3)``."""
        return kinematics.forward_kinematics(self)

    def joint_positions(self) -> NDArray[np.float64]:
        """``(F, J, 3)`` world joint positions in joint (file) order."""
        return kinematics.joint_positions_arrays(
            self._skeleton, self._rotations, self._root_positions, self._translations, self._scales
        )

    def local_scales(self) -> NDArray[np.float64]:
        """``(F, J, 3)`` local scales (ones when the motion has none)."""
        if self._scales is None:
            return np.ones((self.num_frames, len(self._skeleton), 3))
        return np.array(self._scales)

    def end_site_positions(self) -> NDArray[np.float64]:
        """``(F, E, 3)`` world end-site positions."""
        return kinematics.end_site_positions(self._skeleton, self.forward_kinematics())

    def joint_velocities(self) -> NDArray[np.float64]:
        """``(F, J, 3)`` world joint velocities in units per second."""
        return kinematics.joint_velocities(self.joint_positions(), self._frame_time)


def _frame_count(duration: float, dt: float) -> int:
    """Frames at interval ``dt`` that span ``duration`` to within half a frame."""
    return int(np.floor(duration / dt + 0.5)) + 1


def _rebuild_motion(
    skeleton, rotations, root_positions, frame_time, translations, scales, name, source
):
    def own(a):
        return None if a is None else np.array(a)

    return Motion._from_owned(
        skeleton,
        own(rotations),
        own(root_positions),
        frame_time,
        translations=own(translations),
        scales=own(scales),
        name=name,
        source=source,
    )


# ------------------------------------------------------------------------------------------
# Keyframes
# ------------------------------------------------------------------------------------------

Interpolation = Literal["linear", "step", "hermite", "squad", "cubic"]
_INTERPOLATIONS = ("linear", "step", "hermite", "squad", "cubic")
_SMOOTH = ("hermite", "squad")
Ends = Literal["clamp", "loop"]


# --- curve helpers (arrays; quaternions (..., 4) w-first, rotation vectors (..., 3)) ---------


def _key_slopes(times: NDArray, values: NDArray, quat: bool) -> NDArray:
    """``(K-1, ...)`` per-segment slopes: units/s, or for quaternions the constant angular
    velocity (rad/s, parent frame) of the slerp from key k to key k+1."""
    dt = np.diff(times).reshape((-1,) + (1,) * (values.ndim - 1))
    if quat:
        return quat_to_rotvec(quat_mul(values[1:], quat_conjugate(values[:-1]))) / dt
    return np.diff(values, axis=0) / dt


def catmull_rom_tangents(
    times: ArrayLike, values: ArrayLike, *, ends: Ends = "clamp", quaternions: bool | None = None
) -> NDArray[np.float64]:
    """Catmull-Rom tangents at the keys of a curve.

    Args:
        times: ``(K,)`` strictly increasing key times (seconds).
        values: ``(K, ...)`` key values; quaternions when the last axis is 4 (or
            ``quaternions=True``), given hemisphere-consistent from key to key.
        ends: ``"clamp"``: one-sided tangents at the first and last key; ``"loop"``: the
            curve is cyclic (its last key is the first again), the end tangents use the keys
            across the seam.

    Returns:
        ``(K, ...)`` tangents in value units per second
        ``(p[k+1] - p[k-1]) / (t[k+1] - t[k-1])`` (non-uniform Catmull-Rom: the two
        neighbouring segment slopes weighted by their durations), or for quaternions
        ``(K, ..., 3)`` angular velocities in rad/s (parent frame), the same average of the
        neighbouring slerps' angular velocities.
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    quat = v.shape[-1] == 4 if quaternions is None else bool(quaternions)
    k = t.size
    shape = (*v.shape[:-1], 3) if quat else v.shape
    if k < 2:
        return np.zeros(shape)
    s = _key_slopes(t, v, quat)
    dt = np.diff(t).reshape((-1,) + (1,) * (s.ndim - 1))
    out = np.empty(shape)
    out[1:-1] = (dt[:-1] * s[:-1] + dt[1:] * s[1:]) / (dt[:-1] + dt[1:])
    if ends == "loop" and k > 2:
        seam = (dt[-1] * s[-1] + dt[0] * s[0]) / (dt[-1] + dt[0])
        out[0] = seam
        out[-1] = seam
    else:
        out[0] = s[0]
        out[-1] = s[-1]
    return out


def _cmul(a: NDArray, b: NDArray) -> NDArray:
    """Quaternion products of component-first arrays ``(4, ...)``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _cexp(r: NDArray) -> NDArray:
    """Component-first unit quaternions ``(4, ...)`` of rotation vectors ``(3, ...)``."""
    th = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    small = th < 1e-6
    k = np.where(small, 0.5 - th * th / 48.0, np.sin(0.5 * th) / np.where(small, 1.0, th))
    return np.array([np.cos(0.5 * th), k * r[0], k * r[1], k * r[2]])


def _crot(q: NDArray, v: NDArray) -> NDArray:
    """Rotate component-first vectors ``(3, ...)`` by unit quaternions ``(4, ...)``."""
    w, x, y, z = q
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return np.array(
        [
            v[0] + w * tx + (y * tz - z * ty),
            v[1] + w * ty + (z * tx - x * tz),
            v[2] + w * tz + (x * ty - y * tx),
        ]
    )


def squad_arrays(
    times: NDArray,
    q: NDArray,
    w_out: NDArray,
    w_in: NDArray,
    t: NDArray,
    *,
    velocity: bool = False,
) -> NDArray | tuple[NDArray, NDArray]:
    """The C1 quaternion spline through keys, evaluated at times ``t``.

    Each segment is a cumulative cubic Bezier curve on the rotation group (Kim, Kim and Shin
    1995): ``q(s) = q0 exp(B1(s) v1) exp(B2(s) v2) exp(B3(s) v3)`` with the cumulative
    Bernstein bases ``B1 = 1 - (1-s)^3``, ``B2 = 3s^2 - 2s^3``, ``B3 = s^3``; ``v1`` and ``v3``
    are set from the angular velocities at the two keys and ``v2`` so that the curve ends at
    ``q1``. The curve passes through the keys with the given angular velocities, so keys with
    one angular velocity each (``w_in == w_out``) give a C1 curve. Relative rotations are
    taken on the shortest arc, so key signs do not matter and repeated keys are exact (no
    division by a zero angle anywhere).

    Args:
        times: ``(K,)`` key times. q: ``(K, ..., 4)`` unit key rotations.
        w_out, w_in: ``(K, ..., 3)`` angular velocities (rad/s, parent frame) leaving and
            reaching each key.
        t: ``(T,)`` times (held at the ends outside ``[times[0], times[-1]]``).
        velocity: also return the exact angular velocities ``(T, ..., 3)`` (rad/s, parent
            frame; 0 outside the key range).

    Returns:
        ``(T, ..., 4)`` unit quaternions (and velocities).
    """
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    times = np.asarray(times, dtype=np.float64)
    k = times.size
    if k < 2:
        out = np.broadcast_to(q[:1], (t.size, *q.shape[1:])).copy()
        return (out, np.zeros((*out.shape[:-1], 3))) if velocity else out
    # per segment (component-first): v1, v2, v3 of the cumulative Bezier form
    qc = np.moveaxis(q, -1, 0)  # (4, K, ...)
    conj = qc * np.array([1.0, -1.0, -1.0, -1.0]).reshape(4, *(1,) * (qc.ndim - 1))
    dt = np.diff(times).reshape(-1, *(1,) * (q.ndim - 2))
    v1 = dt / 3.0 * _crot(conj[:, :-1], np.moveaxis(w_out, -1, 0)[:, :-1])
    v3 = dt / 3.0 * _crot(conj[:, 1:], np.moveaxis(w_in, -1, 0)[:, 1:])
    rel = _cmul(_cmul(_cexp(-v1), _cmul(conj[:, :-1], qc[:, 1:])), _cexp(-v3))
    v2 = np.moveaxis(quat_to_rotvec(np.moveaxis(rel, 0, -1)), -1, 0)
    i0, i1, s = locate(times, t)
    shape = (-1, *(1,) * (q.ndim - 2))
    s = s.reshape(shape)
    u = 1.0 - s
    b1, b2, b3 = 1.0 - u * u * u, s * s * (3.0 - 2.0 * s), s * s * s
    e1 = _cexp(b1 * v1[:, i0])
    e2 = _cexp(b2 * v2[:, i0])
    e3 = _cexp(b3 * v3[:, i0])
    e23 = _cmul(e2, e3)
    outc = _cmul(qc[:, i0], _cmul(e1, e23))
    # keep the sign continuous with the keys (q and -q are the same rotation)
    ref = u * qc[:, i0] + s * qc[:, i1]
    flip = np.sum(outc * ref, axis=0) < 0
    outc = np.where(flip, -outc, outc)
    out = np.moveaxis(outc, 0, -1)
    if not velocity:
        return np.ascontiguousarray(out)
    minus = np.array([1.0, -1.0, -1.0, -1.0]).reshape(4, *(1,) * (outc.ndim - 1))
    body = (
        _crot(e23 * minus, 3.0 * u * u * v1[:, i0])
        + _crot(e3 * minus, 6.0 * s * u * v2[:, i0])
        + 3.0 * s * s * v3[:, i0]
    )
    segdt = dt[i0]
    inside = ((t >= times[0]) & (t <= times[-1])).reshape(shape)
    w = np.moveaxis(_crot(outc, body), 0, -1) / segdt[..., None]
    return np.ascontiguousarray(out), np.where(inside[..., None], w, 0.0)


def hermite_arrays(
    times: NDArray,
    v: NDArray,
    m_out: NDArray,
    m_in: NDArray,
    t: NDArray,
    derivative: bool = False,
) -> NDArray:
    """Cubic Hermite curve through keys ``v (K, ...)`` at ``times (K,)`` with tangents
    ``m_out``/``m_in (K, ...)`` (units/s) leaving and reaching each key, at ``t (T,)``
    (held outside the keys): ``(T, ...)`` values, or with ``derivative`` their exact time
    derivatives (0 outside the keys)."""
    i0, i1, s = locate(times, t)
    extra = (1,) * (v.ndim - 1)
    dt = (
        (times[i1] - times[i0]).reshape(-1, *extra)
        if times.size > 1
        else np.zeros((t.size, *extra))
    )
    s = s.reshape(-1, *extra)
    p0, p1, m0, m1 = v[i0], v[i1], m_out[i0] * dt, m_in[i1] * dt
    if derivative:
        s2 = s * s
        d = (6 * s2 - 6 * s) * p0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * p1
        d = d + (3 * s2 - 2 * s) * m1
        inside = ((t >= times[0]) & (t <= times[-1])).reshape(-1, *extra) & (dt > 0)
        return np.where(inside, d / np.where(dt > 0, dt, 1.0), 0.0)
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0
        + (s3 - 2 * s2 + s) * m0
        + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * m1
    )


@dataclass(frozen=True, eq=False)
class Track:
    """Keys of one quantity (a joint's rotation, translation or scale, or the root position).

    Attributes:
        times: ``(K,)`` strictly increasing key times in seconds.
        values: ``(K, D)`` key values (``D = 4``: unit quaternions (w, x, y, z), else vectors).
        interpolation: between keys:

            * ``"step"``: hold until the next key;
            * ``"linear"``: slerp on the shortest arc for quaternions, straight lines else;
            * ``"hermite"`` / ``"squad"`` (the same curves): vectors follow a cubic Hermite
              curve, quaternions the C1 spline of :func:`squad_arrays`; tangents are the
              Catmull-Rom ones (:func:`catmull_rom_tangents`) unless given;
            * ``"cubic"``: glTF's CUBICSPLINE: a cubic Hermite of the raw components with the
              given tangents (quaternion results normalised).
        in_tangents, out_tangents: ``None`` (automatic) or ``(K, D)`` tangents in value units
            per second reaching and leaving each key; for quaternion tracks with
            ``"hermite"``/``"squad"`` they are ``(K, 3)`` angular velocities (rad/s, in the
            parent frame the rotation is expressed in); ``"cubic"`` needs ``(K, 4)``
            quaternion derivatives.
        ends: ``"clamp"`` or ``"loop"`` (the track is a cycle: automatic tangents at the first
            and last key look across the seam, so looped playback stays C1).

    Before the first and after the last key the track holds its end values.
    """

    times: NDArray[np.float64]
    values: NDArray[np.float64]
    interpolation: str = "linear"
    in_tangents: NDArray[np.float64] | None = None
    out_tangents: NDArray[np.float64] | None = None
    ends: str = "clamp"

    @staticmethod
    def make(
        times: ArrayLike,
        values: ArrayLike,
        dim: int,
        what: str,
        interpolation: str = "linear",
        in_tangents: ArrayLike | None = None,
        out_tangents: ArrayLike | None = None,
        ends: str = "clamp",
    ) -> Track:
        """A validated track (quaternion keys normalised and, except for ``"cubic"``, made
        hemisphere-consistent). ``what`` names the track in error messages."""
        if interpolation not in _INTERPOLATIONS:
            raise MotionError(
                f"{what}: interpolation must be one of {_INTERPOLATIONS}, got {interpolation!r}"
            )
        if ends not in ("clamp", "loop"):
            raise MotionError(f"{what}: ends must be 'clamp' or 'loop', got {ends!r}")
        t = np.atleast_1d(np.array(times, dtype=np.float64))
        if t.ndim != 1 or t.size == 0:
            raise MotionError(f"{what}: key times must be a non-empty 1-D array")
        if not np.all(np.isfinite(t)):
            raise MotionError(f"{what}: key times must be finite")
        if np.any(np.diff(t) <= 0):
            bad = int(np.argmax(np.diff(t) <= 0))
            raise MotionError(
                f"{what}: key times must be strictly increasing (key {bad + 1} at "
                f"{t[bad + 1]:g} s is not after key {bad} at {t[bad]:g} s)"
            )
        v = _frozen(values, (t.size, dim), f"{what} values")
        if not np.all(np.isfinite(v)):
            raise MotionError(f"{what}: key values must be finite")
        tin = tout = None
        if interpolation == "cubic":
            if in_tangents is None or out_tangents is None:
                raise MotionError(f"{what}: cubic interpolation needs in and out tangents")
            tin = _frozen(in_tangents, (t.size, dim), f"{what} in-tangents")
            tout = _frozen(out_tangents, (t.size, dim), f"{what} out-tangents")
            if dim == 4 and np.any(np.linalg.norm(v, axis=-1) < 1e-12):
                raise MotionError(f"{what}: zero quaternion key")
        else:
            if dim == 4:
                v = _unit_quats(v, (t.size, 4), f"{what} values")
                v = quat_unroll(v, axis=0)
                v.setflags(write=False)
            if (in_tangents is None) != (out_tangents is None):
                raise MotionError(f"{what}: give both in and out tangents, or neither")
            if in_tangents is not None:
                if interpolation not in _SMOOTH:
                    raise MotionError(
                        f"{what}: tangents need interpolation 'hermite' or 'squad', "
                        f"not {interpolation!r}"
                    )
                td = 3 if dim == 4 else dim
                tin = _frozen(in_tangents, (t.size, td), f"{what} in-tangents")
                tout = _frozen(out_tangents, (t.size, td), f"{what} out-tangents")
                if not (np.all(np.isfinite(tin)) and np.all(np.isfinite(tout))):
                    raise MotionError(f"{what}: tangents must be finite")
        t.setflags(write=False)
        return Track(t, v, interpolation, tin, tout, ends)

    @property
    def is_rotation(self) -> bool:
        """Whether the values are quaternions (``D == 4``)."""
        return self.values.shape[1] == 4

    def tangents(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(in, out)`` tangents at the keys that the curve uses: the given ones, or the
        automatic Catmull-Rom ones (both the same: C1), see the class doc for units."""
        if self.in_tangents is not None and self.out_tangents is not None:
            return self.in_tangents, self.out_tangents
        m = catmull_rom_tangents(
            self.times, self.values, ends=self.ends, quaternions=self.is_rotation
        )
        return m, m

    def sample(self, t: ArrayLike) -> NDArray[np.float64]:
        """``(T, D)`` values at times ``t (T,)`` seconds."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        quat = self.is_rotation
        if self.interpolation in _SMOOTH:
            m_in, m_out = self.tangents()
            if quat:
                return squad_arrays(self.times, self.values, m_out, m_in, t)
            return hermite_arrays(self.times, self.values, m_out, m_in, t)
        i0, i1, a = locate(self.times, t)
        if self.interpolation == "step":
            return self.values[np.where(a >= 1.0, i1, i0)]
        if self.interpolation == "cubic":
            out = hermite_arrays(self.times, self.values, self.out_tangents, self.in_tangents, t)
            if quat:
                out = out / np.linalg.norm(out, axis=-1, keepdims=True)
            return out
        if quat:
            return quat_slerp(self.values[i0], self.values[i1], a)
        return self.values[i0] + a[:, None] * (self.values[i1] - self.values[i0])

    def derivative(self, t: ArrayLike) -> NDArray[np.float64]:
        """``(T, D)`` exact time derivative of the curve at ``t`` (value units per second;
        0 outside the keys and for ``"step"``). For quaternion tracks this is ``dq/dt``
        (``= 0.5 * (0, omega) * q``, see :meth:`angular_velocity`)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if self.is_rotation:
            q = self.sample(t)
            w = self.angular_velocity(t)
            return 0.5 * quat_mul(np.concatenate([np.zeros((t.size, 1)), w], axis=-1), q)
        if self.interpolation == "step" or self.times.size < 2:
            return np.zeros((t.size, self.values.shape[1]))
        if self.interpolation in _SMOOTH:
            m_in, m_out = self.tangents()
            return hermite_arrays(self.times, self.values, m_out, m_in, t, derivative=True)
        if self.interpolation == "cubic":
            return hermite_arrays(
                self.times, self.values, self.out_tangents, self.in_tangents, t, derivative=True
            )
        i0, _, _ = locate(self.times, t)
        s = _key_slopes(self.times, self.values, False)[i0]
        inside = (t >= self.times[0]) & (t <= self.times[-1])
        return np.where(inside[:, None], s, 0.0)

    def angular_velocity(self, t: ArrayLike) -> NDArray[np.float64]:
        """``(T, 3)`` exact angular velocity of a quaternion track at ``t``: rad/s, as a
        rotation vector in the parent frame the rotation is expressed in (``dq/dt =
        0.5 * (0, omega) * q``); 0 outside the keys and for ``"step"``. At a key the
        velocity of the segment that starts there is returned (the last key: the one that
        ends there)."""
        if not self.is_rotation:
            raise MotionError("angular_velocity: this track holds vectors, not rotations")
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if self.interpolation == "step" or self.times.size < 2:
            return np.zeros((t.size, 3))
        inside = ((t >= self.times[0]) & (t <= self.times[-1]))[:, None]
        if self.interpolation in _SMOOTH:
            m_in, m_out = self.tangents()
            return squad_arrays(self.times, self.values, m_out, m_in, t, velocity=True)[1]
        if self.interpolation == "cubic":
            p = hermite_arrays(self.times, self.values, self.out_tangents, self.in_tangents, t)
            dp = hermite_arrays(
                self.times, self.values, self.out_tangents, self.in_tangents, t, derivative=True
            )
            n = np.linalg.norm(p, axis=-1, keepdims=True)
            q = p / n
            dq = (dp - q * np.sum(q * dp, axis=-1, keepdims=True)) / n
            return np.where(inside, 2.0 * quat_mul(dq, quat_conjugate(q))[:, 1:], 0.0)
        i0, _, _ = locate(self.times, t)
        return np.where(inside, _key_slopes(self.times, self.values, True)[i0], 0.0)

    def as_cubic(self) -> Track:
        """This curve as a ``"cubic"`` track (glTF CUBICSPLINE: component-wise Hermite with
        explicit tangents), for writers that know only step, linear and cubic. Vector tracks
        give the same curve exactly; quaternion tracks get ``dq/dt`` at the keys, so values
        and first derivatives agree at the keys and the curve in between is close to (not
        exactly) the C1 spline. ``"linear"``/``"step"``/``"cubic"`` tracks are returned as
        they are."""
        if self.interpolation not in _SMOOTH:
            return self
        m_in, m_out = self.tangents()
        if self.is_rotation:
            q = self.values

            def dq(w):
                return 0.5 * quat_mul(np.concatenate([np.zeros((len(w), 1)), w], axis=-1), q)

            m_in, m_out = dq(m_in), dq(m_out)
        return Track.make(
            self.times, self.values, self.values.shape[1], "track", "cubic", m_in, m_out, self.ends
        )

    # -- editing (new tracks; a Track is immutable) --------------------------------------

    def key_index(self, t: float, tol: float = 1e-9) -> int | None:
        """Index of the key at time ``t`` (within ``tol`` seconds), or ``None``."""
        i = int(np.argmin(np.abs(self.times - t)))
        return i if abs(float(self.times[i]) - t) <= tol else None

    def _replace(self, times, values, tin=None, tout=None) -> Track:
        return Track.make(
            times,
            values,
            self.values.shape[1],
            "track",
            self.interpolation,
            tin,
            tout,
            self.ends,
        )

    def with_key(self, t: float, value: ArrayLike | None = None) -> Track:
        """A track with a key at ``t`` seconds holding ``value`` (default: the curve's value
        there, so the curve is unchanged at ``t``); an existing key at ``t`` is replaced.
        Given tangents get the curve's derivative at ``t`` for the new key."""
        t = float(t)
        if not np.isfinite(t):
            raise MotionError(f"key time must be finite, got {t}")
        val = self.sample([t])[0] if value is None else np.asarray(value, dtype=np.float64)
        i = self.key_index(t)
        has_tan = self.in_tangents is not None
        if has_tan:
            tan = self.angular_velocity([t])[0] if self.is_rotation else self.derivative([t])[0]
        if i is not None:
            v = np.array(self.values)
            v[i] = val
            return self._replace(self.times, v, self.in_tangents, self.out_tangents)
        j = int(np.searchsorted(self.times, t))
        times = np.insert(self.times, j, t)
        v = np.insert(self.values, j, val, axis=0)
        tin = tout = None
        if has_tan:
            tin = np.insert(self.in_tangents, j, tan, axis=0)
            tout = np.insert(self.out_tangents, j, tan, axis=0)
        return self._replace(times, v, tin, tout)

    def without_key(self, i: int) -> Track:
        """A track without key ``i`` (a track keeps at least one key)."""
        if self.times.size < 2:
            raise MotionError("cannot delete the only key of a track")
        tin = None if self.in_tangents is None else np.delete(self.in_tangents, i, axis=0)
        tout = None if self.out_tangents is None else np.delete(self.out_tangents, i, axis=0)
        return self._replace(np.delete(self.times, i), np.delete(self.values, i, axis=0), tin, tout)

    def with_key_time(self, i: int, t: float) -> Track:
        """A track with key ``i`` moved to ``t`` seconds (it must stay between its
        neighbours: key times out of order are an error)."""
        times = np.array(self.times)
        times[i] = float(t)
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise MotionError(
                f"move_key: key times out of order: moving the key at {self.times[i]:g} s to "
                f"{t:g} s would pass a neighbouring key"
            )
        return self._replace(times, self.values, self.in_tangents, self.out_tangents)


TrackSpec = Track | tuple[ArrayLike, ArrayLike]


class KeyframeMotion:
    """A motion given by key postures at key times.

    Each joint's rotation, the root position and (optionally) each joint's translation and
    scale is a :class:`Track` with its own key times and interpolation, so per-joint key times
    are allowed (three.js's clip-of-tracks model). Between keys rotations are slerped (shortest
    arc) and positions interpolated linearly (``interpolation="linear"``), held (``"step"``),
    or follow smooth curves (``"hermite"`` or ``"squad"``: Catmull-Rom cubic Hermite curves
    for positions and the C1 quaternion spline of :func:`squad_arrays` for rotations, with
    exact angular velocities from :meth:`angular_velocities`); glTF's ``"cubic"`` tracks
    carry their own tangents. Editing (:meth:`insert_key`, :meth:`move_key`,
    :meth:`delete_key`, :meth:`set_rotation`) returns a new keyframe motion.

    Args:
        skeleton: the skeleton.
        key_times: ``(K,)`` strictly increasing key times in seconds, shared by all tracks.
        rotations: ``(K, J, 4)`` key rotations.
        root_positions: ``(K, 3)`` key root positions.
        translations: optional ``(K, J, 3)`` key local translations.
        scales: optional ``(K, J, 3)`` key local scales.
        name: a label.
        interpolation: ``"linear"`` (slerp), ``"step"``, ``"hermite"`` or ``"squad"`` (smooth
            C1 curves through the keys; see :class:`Track`).
        ends: ``"clamp"`` or ``"loop"`` (a cycle: the last key is the first again; smooth
            curves stay C1 across the seam when sampled with ``mode="loop"``).

    Use :meth:`from_tracks` for per-joint key times and :meth:`from_motion` to take keys from a
    motion's frames.
    """

    __slots__ = ("_interp", "_name", "_root", "_rot", "_scale", "_skeleton", "_trans")

    def __init__(
        self,
        skeleton: Skeleton,
        key_times: ArrayLike,
        rotations: ArrayLike,
        root_positions: ArrayLike,
        *,
        translations: ArrayLike | None = None,
        scales: ArrayLike | None = None,
        name: str = "",
        interpolation: Interpolation = "linear",
        ends: Ends = "clamp",
    ) -> None:
        if interpolation not in ("linear", "step", "hermite", "squad"):
            raise MotionError(
                "interpolation must be 'linear', 'step', 'hermite' or 'squad', got "
                f"{interpolation!r}"
            )
        j = len(skeleton)
        t = np.atleast_1d(np.asarray(key_times, dtype=np.float64))
        rot = np.asarray(rotations, dtype=np.float64)
        if rot.shape != (t.size, j, 4):
            raise MotionError(f"key rotations must have shape ({t.size}, {j}, 4), got {rot.shape}")
        names = skeleton.names

        def per_joint(arr, what):
            if arr is None:
                return None
            a = np.asarray(arr, dtype=np.float64)
            if a.shape != (t.size, j, 3):
                raise MotionError(f"key {what} must have shape ({t.size}, {j}, 3), got {a.shape}")
            return tuple(
                Track.make(t, a[:, i], 3, f"{what} of {names[i]!r}", interpolation, ends=ends)
                for i in range(j)
            )

        rot_tracks = tuple(
            Track.make(t, rot[:, i], 4, f"joint {names[i]!r}", interpolation, ends=ends)
            for i in range(j)
        )
        root_track = Track.make(t, root_positions, 3, "root positions", interpolation, ends=ends)
        self._init(
            skeleton,
            rot_tracks,
            root_track,
            per_joint(translations, "translations"),
            per_joint(scales, "scales"),
            name,
            interpolation,
        )

    def _init(self, skeleton, rot, root, trans, scale, name, interpolation) -> None:
        self._skeleton = skeleton
        self._rot = rot
        self._root = root
        self._trans = trans
        self._scale = scale
        self._name = str(name)
        self._interp = interpolation

    @classmethod
    def from_tracks(
        cls,
        skeleton: Skeleton,
        rotations: Mapping[str | int, TrackSpec],
        root_positions: TrackSpec | None = None,
        *,
        translations: Mapping[str | int, TrackSpec] | None = None,
        scales: Mapping[str | int, TrackSpec] | None = None,
        base: Posture | None = None,
        name: str = "",
        interpolation: Interpolation = "linear",
    ) -> KeyframeMotion:
        """A keyframe motion from per-joint tracks.

        Args:
            rotations: joint (name or index) -> ``Track`` or ``(times (K,), quats (K, 4))``.
            root_positions: ``Track`` or ``(times, (K, 3))``; default: held at the base pose.
            translations, scales: joint -> ``Track`` or ``(times, (K, 3))``.
            base: the pose that joints without a track hold (default: the rest pose); joint
                tracks replace its values.
            interpolation: for tracks given as tuples.
        """
        j = len(skeleton)
        base = Posture.rest(skeleton) if base is None else base
        if base.skeleton is not skeleton and not base.skeleton.same_topology(skeleton):
            raise MotionError("from_tracks: the base posture belongs to another skeleton")

        def build(spec: TrackSpec, dim: int, what: str) -> Track:
            if isinstance(spec, Track):
                if spec.values.shape[1] != dim:
                    raise MotionError(f"{what}: expected {dim} values per key")
                return spec
            t, v = spec
            return Track.make(t, v, dim, what, interpolation)

        def held(value: NDArray, what: str) -> Track:
            return Track.make([0.0], np.asarray(value)[None], value.shape[-1], what)

        rot: list[Track] = [
            held(base.rotations[i], f"joint {skeleton.names[i]!r}") for i in range(j)
        ]
        for key, spec in rotations.items():
            i = skeleton.index(key)
            rot[i] = build(spec, 4, f"joint {skeleton.names[i]!r}")
        root = (
            held(base.root_position, "root positions")
            if root_positions is None
            else build(root_positions, 3, "root positions")
        )
        trans = None
        if translations or base.translations is not None:
            local = base.local_translations()
            tl = [held(local[i], f"translation {i}") for i in range(j)]
            for key, spec in (translations or {}).items():
                i = skeleton.index(key)
                tl[i] = build(spec, 3, f"translation of {skeleton.names[i]!r}")
            trans = tuple(tl)
        scale = None
        if scales or base.scales is not None:
            bs = np.ones((j, 3)) if base.scales is None else base.scales
            sl = [held(bs[i], f"scale {i}") for i in range(j)]
            for key, spec in (scales or {}).items():
                i = skeleton.index(key)
                sl[i] = build(spec, 3, f"scale of {skeleton.names[i]!r}")
            scale = tuple(sl)
        obj = cls.__new__(cls)
        obj._init(skeleton, tuple(rot), root, trans, scale, name, interpolation)
        return obj

    @classmethod
    def from_motion(
        cls,
        motion: Motion,
        key_frames: ArrayLike,
        name: str | None = None,
        *,
        interpolation: Interpolation = "linear",
        ends: Ends = "clamp",
    ) -> KeyframeMotion:
        """Keys at the given frame indices of ``motion`` (times are those frames' times;
        indices must be increasing)."""
        idx = np.asarray(key_frames, dtype=np.int64)
        if idx.ndim != 1 or idx.size == 0:
            raise MotionError("key_frames must be a non-empty list of frame indices")
        if np.any(idx < 0) or np.any(idx >= motion.num_frames):
            raise MotionError(f"key frame out of range for {motion.num_frames} frames")
        tr = None if motion.translations is None else motion.translations[idx]
        sc = None if motion.scales is None else motion.scales[idx]
        return cls(
            motion.skeleton,
            idx * motion.frame_time,
            motion.rotations[idx],
            motion.root_positions[idx],
            translations=tr,
            scales=sc,
            name=motion.name if name is None else name,
            interpolation=interpolation,
            ends=ends,
        )

    @property
    def skeleton(self) -> Skeleton:
        return self._skeleton

    @property
    def name(self) -> str:
        return self._name

    @property
    def interpolation(self) -> str:
        """The default interpolation the tracks were built with."""
        return self._interp

    @property
    def rotation_tracks(self) -> tuple[Track, ...]:
        return self._rot

    @property
    def root_track(self) -> Track:
        return self._root

    @property
    def translation_tracks(self) -> tuple[Track, ...] | None:
        return self._trans

    @property
    def scale_tracks(self) -> tuple[Track, ...] | None:
        return self._scale

    def _all_tracks(self) -> list[Track]:
        return [*self._rot, self._root, *(self._trans or ()), *(self._scale or ())]

    @property
    def key_times(self) -> NDArray[np.float64]:
        """All key times of all tracks, sorted and unique."""
        return np.unique(np.concatenate([t.times for t in self._all_tracks()]))

    def _timed_tracks(self) -> list[Track]:
        """Tracks with at least two keys (one-key tracks hold a value and span no time)."""
        timed = [t for t in self._all_tracks() if t.times.size > 1]
        return timed or self._all_tracks()

    @property
    def start_time(self) -> float:
        """Time of the first key (of tracks with more than one key)."""
        return float(min(t.times[0] for t in self._timed_tracks()))

    @property
    def end_time(self) -> float:
        """Time of the last key (of tracks with more than one key)."""
        return float(max(t.times[-1] for t in self._timed_tracks()))

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    @property
    def frame_time(self) -> None:
        """``None``: keys have no frame grid (the clip protocol's answer for keyframes)."""
        return None

    def sample_arrays(self, times: ArrayLike, mode: SampleMode = "clamp") -> PoseArrays:
        """Poses at ``times`` seconds as :class:`~animkit.clip.PoseArrays` (rotations
        ``(T, J, 4)``, root positions ``(T, 3)``, translations and scales ``(T, J, 3)`` or
        ``None``). ``mode="loop"`` wraps with period :attr:`duration` from :attr:`start_time`."""
        t = wrap_times(times, self.start_time, self.duration, mode)
        rot = np.stack([tr.sample(t) for tr in self._rot], axis=1)
        root = self._root.sample(t)
        trans = None
        if self._trans is not None:
            trans = np.stack([tr.sample(t) for tr in self._trans], axis=1)
        scale = None
        if self._scale is not None:
            scale = np.stack([tr.sample(t) for tr in self._scale], axis=1)
        return PoseArrays(rot, root, trans, scale)

    def posture_at(self, t: float, mode: SampleMode = "clamp") -> Posture:
        """The posture at time ``t`` seconds."""
        return posture_from_arrays(self._skeleton, self.sample_arrays([float(t)], mode))

    def angular_velocities(self, times: ArrayLike) -> NDArray[np.float64]:
        """``(T, J, 3)`` exact angular velocity of every joint's local rotation at ``times``
        seconds (rad/s, rotation vectors in the parent frame; ``[:, 0]`` is the root
        orientation's, in world), from the curves (see :meth:`Track.angular_velocity`)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        return np.stack([tr.angular_velocity(t) for tr in self._rot], axis=1)

    # ---------------------------------------------------------------- editing

    def _with_tracks(self, rot=None, root=None, trans=None, scale=None) -> KeyframeMotion:
        obj = KeyframeMotion.__new__(KeyframeMotion)
        obj._init(
            self._skeleton,
            self._rot if rot is None else tuple(rot),
            self._root if root is None else root,
            self._trans if trans is None else tuple(trans),
            self._scale if scale is None else tuple(scale),
            self._name,
            self._interp,
        )
        return obj

    def _groups(self):
        return [
            ("rot", list(self._rot)),
            ("root", [self._root]),
            ("trans", list(self._trans or ())),
            ("scale", list(self._scale or ())),
        ]

    def _rebuild(self, groups) -> KeyframeMotion:
        g = dict(groups)
        return self._with_tracks(
            rot=g["rot"],
            root=g["root"][0],
            trans=g["trans"] if self._trans is not None else None,
            scale=g["scale"] if self._scale is not None else None,
        )

    def insert_key(self, t: float, posture: Posture | None = None) -> KeyframeMotion:
        """A new keyframe motion with a key at ``t`` seconds on every track, holding
        ``posture`` (default: the current curves' posture at ``t``, so the motion is unchanged
        there); existing keys at ``t`` are replaced."""
        if posture is not None:
            if not posture.skeleton.same_topology(self._skeleton):
                raise MotionError("insert_key: posture belongs to another skeleton")
            vals = {
                "rot": list(posture.rotations),
                "root": [posture.root_position],
                "trans": list(posture.local_translations()),
                "scale": list(
                    np.ones((len(self._skeleton), 3)) if posture.scales is None else posture.scales
                ),
            }
        groups = []
        for kind, tracks in self._groups():
            new = []
            for i, tr in enumerate(tracks):
                new.append(tr.with_key(t, None if posture is None else vals[kind][i]))
            groups.append((kind, new))
        return self._rebuild(groups)

    def _key_tracks(self, t: float, what: str):
        found = False
        for _kind, tracks in self._groups():
            for tr in tracks:
                if tr.key_index(t) is not None:
                    found = True
        if not found:
            raise MotionError(f"{what}: no key at {t:g} s (key times: {self.key_times})")

    def delete_key(self, t: float) -> KeyframeMotion:
        """A new keyframe motion without the keys at ``t`` seconds (on every track that has
        one; a track keeps at least one key)."""
        self._key_tracks(t, "delete_key")
        groups = []
        for kind, tracks in self._groups():
            new = []
            for tr in tracks:
                i = tr.key_index(t)
                new.append(tr if i is None or tr.times.size < 2 else tr.without_key(i))
            groups.append((kind, new))
        return self._rebuild(groups)

    def move_key(self, t: float, new_t: float) -> KeyframeMotion:
        """A new keyframe motion whose keys at ``t`` seconds are at ``new_t`` (on every track
        that has one). Moving a key past a neighbouring key raises (key times out of order)."""
        self._key_tracks(t, "move_key")
        groups = []
        for kind, tracks in self._groups():
            new = []
            for tr in tracks:
                i = tr.key_index(t)
                new.append(tr if i is None else tr.with_key_time(i, new_t))
            groups.append((kind, new))
        return self._rebuild(groups)

    def set_rotation(self, joint: str | int, t: float, rotation: ArrayLike) -> KeyframeMotion:
        """A new keyframe motion with ``joint``'s rotation (``(4,)`` quaternion, local) at the
        key at ``t`` seconds set to ``rotation`` (a key is added to that joint's track when it
        has none at ``t``)."""
        j = self._skeleton.index(joint)
        q = np.asarray(rotation, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-12:
            raise MotionError(f"set_rotation: rotation must be a non-zero (4,) quaternion, got {q}")
        rot = list(self._rot)
        rot[j] = rot[j].with_key(t, q / np.linalg.norm(q))
        return self._with_tracks(rot=rot)

    def key_interval(self) -> float | None:
        """The common spacing of the key times when they lie on a regular grid (a sampled
        motion stored as keys, as glTF exporters write them), else ``None``."""
        t = self.key_times
        if t.size < 3:
            return None
        d = np.diff(t)
        step = float(t[-1] - t[0]) / (t.size - 1)  # over the whole span: no drift
        if step > 0 and np.allclose(d, step, rtol=1e-3, atol=1e-6):
            return step
        return None

    def to_motion(
        self, fps: float | None = 30.0, *, start: float | None = None, end: float | None = None
    ) -> Motion:
        """Sample at ``fps`` frames per second from ``start`` to ``end`` (default: first to last
        key): ``round((end - start) * fps) + 1`` frames, so the duration is kept to within half
        a frame and keys on the frame grid are all frames. ``fps=None`` uses the keys' own
        spacing when they are regular (:meth:`key_interval`), else 30."""
        if fps is None:
            step = self.key_interval()
            fps = 30.0 if step is None else 1.0 / step
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise MotionError(f"fps must be positive, got {fps}")
        t0 = self.start_time if start is None else float(start)
        t1 = self.end_time if end is None else float(end)
        dt = 1.0 / fps
        n = _frame_count(t1 - t0, dt)
        times = t0 + np.arange(max(n, 1)) * dt
        rot, root, tr, sc = self.sample_arrays(times)
        return Motion(self._skeleton, rot, root, dt, translations=tr, scales=sc, name=self._name)

    def __repr__(self) -> str:
        nm = f" {self._name!r}" if self._name else ""
        return (
            f"<KeyframeMotion{nm}: {self.key_times.size} key times over {self.duration:.4g} s, "
            f"{len(self._skeleton)} joints>"
        )
