"""Playback state of one clip: time, speed, looping and root motion.

A clip (see :mod:`animkit.clip`) is data; an :class:`Action` plays it, as three.js's
``AnimationAction`` and ozz's sampling context keep runtime state out of the clip::

    walk = Action(load_default().motions["walk"])   # loop=True, root_motion=True
    for _ in range(300):
        posture = walk.step(1 / 30)                  # advance 1/30 s of clip time * speed

**Root motion.** A looping walk cycle ends metres ahead of where it starts. Played with
``root_motion=True`` each new cycle starts where (and facing where) the last one ended: cycle
``k`` is moved by ``G**k``, where ``G`` is the rigid ground motion (a horizontal translation and
a turn about +Y) that takes the body's ground frame at the clip's start to its ground frame at
the end (see :mod:`animkit.trajectory`). With ``root_motion=False`` every cycle replays in
place, jumping back at the loop.

**Time.** :attr:`elapsed` is the playback time since the start of cycle 0 (seconds of clip time;
it may be negative when playing backwards); :attr:`time` is the clip's own time, in
``[start_time, start_time + duration]``; :attr:`cycle` counts the loops. Looping follows the
clip's rule: the period is the clip's duration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._arrays import finite_number as _finite
from .body import body_root
from .clip import Clip, posture_from_arrays
from .errors import MotionError
from .motion import Posture
from .rotations import quat_apply, quat_mul
from .trajectory import facing_angles, forward_axis, ground_frames, yaw_quaternions

__all__ = ["Action"]


class Action:
    """Plays a clip.

    Args:
        clip: anything that follows the clip protocol (Motion, KeyframeMotion, ...).
        speed: clip seconds per second of :meth:`step`'s ``dt`` (negative plays backwards).
        loop: wrap at the clip's end (else hold the end pose; :attr:`finished` turns True).
        root_motion: when looping, carry the character on by the clip's ground displacement
            and turn per cycle instead of jumping back.
    """

    __slots__ = ("_clip", "_cycle_motion", "_elapsed", "loop", "root_motion", "speed")

    def __init__(
        self, clip: Clip, *, speed: float = 1.0, loop: bool = True, root_motion: bool = True
    ) -> None:
        for attr in ("skeleton", "duration", "start_time", "sample_arrays"):
            if not hasattr(clip, attr):
                raise MotionError(
                    f"Action needs a clip (Motion, KeyframeMotion, ...); "
                    f"{type(clip).__name__} has no {attr!r}"
                )
        self._clip = clip
        self.speed = _finite(speed, "speed")
        self.loop = bool(loop)
        self.root_motion = bool(root_motion)
        self._elapsed = 0.0
        self._cycle_motion: tuple[complex, float] | None = None

    # ------------------------------------------------------------------ state

    @property
    def clip(self) -> Clip:
        return self._clip

    @property
    def duration(self) -> float:
        return float(self._clip.duration)

    @property
    def elapsed(self) -> float:
        """Playback time since the start of cycle 0, in clip seconds."""
        return self._elapsed

    @property
    def cycle(self) -> int:
        """How many times playback has wrapped (0 in the first pass; negative backwards)."""
        d = self.duration
        if not self.loop or d <= 0:
            return 0
        return math.floor(self._elapsed / d)

    @property
    def time(self) -> float:
        """The clip's own time now, in ``[start_time, start_time + duration]``."""
        d = self.duration
        s = float(self._clip.start_time)
        if d <= 0:
            return s
        if self.loop:
            return s + (self._elapsed - self.cycle * d)
        return s + min(max(self._elapsed, 0.0), d)

    @property
    def finished(self) -> bool:
        """True when a non-looping action has reached its end (or start, backwards)."""
        if self.loop:
            return False
        d = self.duration
        return self._elapsed >= d if self.speed >= 0 else self._elapsed <= 0.0

    # ------------------------------------------------------------------ playing

    def step(self, dt: float) -> Posture:
        """Advance by ``dt`` seconds times :attr:`speed` and return the posture there."""
        self._elapsed += _finite(dt, "dt") * self.speed
        if not self.loop:
            self._elapsed = min(max(self._elapsed, 0.0), max(self.duration, 0.0))
        return self.posture()

    def seek(self, t: float) -> Posture:
        """Jump to playback time ``t`` seconds (:attr:`elapsed`; ``0`` is the clip's start,
        ``t`` beyond the duration of a looping action is a later cycle)."""
        self._elapsed = _finite(t, "t")
        if not self.loop:
            self._elapsed = min(max(self._elapsed, 0.0), max(self.duration, 0.0))
        return self.posture()

    def posture(self) -> Posture:
        """The posture at the current time, moved by the root motion of past cycles."""
        arrays = self._clip.sample_arrays([self.time], "clamp")
        k = self.cycle
        if k != 0 and self.root_motion:
            rot, root, tr, sc = arrays
            q, shift = self.cycle_transform(k)
            root = quat_apply(q, root) + shift
            rot = np.array(rot)
            rot[:, 0] = quat_mul(q, rot[:, 0])
            arrays = type(arrays)(rot, root, tr, sc)
        return posture_from_arrays(self._clip.skeleton, arrays)

    def cycle_transform(self, k: int | None = None) -> tuple[NDArray[np.float64], NDArray]:
        """The rigid ground motion applied to cycle ``k`` (default: the current one): a
        rotation ``(4,)`` about +Y and a horizontal translation ``(3,)``, world position
        ``x -> quat_apply(rotation, x) + translation``. Identity without root motion."""
        k = self.cycle if k is None else int(k)
        if k == 0 or not self.root_motion or not self.loop:
            return np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
        tau, delta = self._per_cycle()
        # G(c) = e^{i delta} c + tau on the ground plane, c = z + i x; closed form of G**k
        rot_k = complex(math.cos(k * delta), math.sin(k * delta))
        step = complex(math.cos(delta), math.sin(delta))
        if abs(1.0 - step) < 1e-12:
            shift = k * tau
        else:
            shift = tau * (1.0 - rot_k) / (1.0 - step)
        return yaw_quaternions(k * delta), np.array([shift.imag, 0.0, shift.real])

    def _per_cycle(self) -> tuple[complex, float]:
        if self._cycle_motion is None:
            clip = self._clip
            s, d = float(clip.start_time), float(clip.duration)
            fwd = forward_axis(clip)
            arrays = clip.sample_arrays([s, s + d], "clamp")
            g, _ = ground_frames(clip.skeleton, arrays, body_root(clip), fwd)
            turn = facing_angles(clip, fwd)  # unwrapped: a 270-degree turn stays one
            delta = float(turn[-1] - turn[0])
            c0 = complex(g[0, 2], g[0, 0])
            c1 = complex(g[1, 2], g[1, 0])
            tau = c1 - complex(math.cos(delta), math.sin(delta)) * c0
            self._cycle_motion = (tau, delta)
        return self._cycle_motion

    def __repr__(self) -> str:
        return (
            f"<Action of {getattr(self._clip, 'name', '') or type(self._clip).__name__!r} at "
            f"t={self.time:.4g} s, cycle {self.cycle}, speed {self.speed:g}>"
        )
