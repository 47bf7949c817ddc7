"""The clip protocol: what every playable motion offers, whatever stores it.

A *clip* is anything that can be sampled at times in seconds: a :class:`~animkit.Motion`
(frames at a fixed interval), a :class:`~animkit.KeyframeMotion` (keys per track), and the
blended, warped and retargeted results built on them. Callers use the protocol and never
branch on the type::

    clip.skeleton        the Skeleton it poses
    clip.name            a label
    clip.start_time      time of its first frame or key (seconds)
    clip.duration        seconds from the first to the last frame or key
    clip.frame_time      seconds between frames, or None when the clip has no frame grid
    clip.sample_arrays(times, mode) -> PoseArrays
    clip.posture_at(t, mode) -> Posture

The loop rule is the clip's: with ``mode="loop"`` time wraps with period ``duration`` into
``[start_time, start_time + duration)``, so the last frame (or key) and the first are the same
instant of a cycle: a cyclic clip stores its first pose again at the end. ``mode="clamp"``
holds the end poses. Playback state (time, speed, looping, root motion) is not in the clip but
in an :class:`~animkit.action.Action`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import MotionError

if TYPE_CHECKING:
    from .motion import Posture
    from .skeleton import Skeleton

__all__ = ["Clip", "PoseArrays", "SampleMode", "locate", "wrap_times"]

SampleMode = Literal["clamp", "loop"]


class PoseArrays(NamedTuple):
    """Poses at ``T`` times as arrays (the fields of :class:`~animkit.Posture`, stacked).

    Attributes:
        rotations: ``(T, J, 4)`` local joint rotations (w, x, y, z).
        root_positions: ``(T, 3)`` world position of joint 0.
        translations: ``(T, J, 3)`` local joint translations, or ``None`` (the offsets).
        scales: ``(T, J, 3)`` local scales, or ``None`` (ones).
    """

    rotations: NDArray[np.float64]
    root_positions: NDArray[np.float64]
    translations: NDArray[np.float64] | None
    scales: NDArray[np.float64] | None


@runtime_checkable
class Clip(Protocol):
    """What a playable motion offers (see the module docstring)."""

    @property
    def skeleton(self) -> Skeleton: ...

    @property
    def name(self) -> str: ...

    @property
    def start_time(self) -> float: ...

    @property
    def duration(self) -> float: ...

    @property
    def frame_time(self) -> float | None: ...

    def sample_arrays(self, times: ArrayLike, mode: SampleMode = "clamp") -> PoseArrays: ...

    def posture_at(self, t: float, mode: SampleMode = "clamp") -> Posture: ...


def check_mode(mode: str) -> None:
    if mode not in ("clamp", "loop"):
        raise MotionError(f"mode must be 'clamp' or 'loop', got {mode!r}")


def wrap_times(
    times: ArrayLike, start: float, duration: float, mode: SampleMode
) -> NDArray[np.float64]:
    """``times`` (seconds) checked to be finite and, for ``mode="loop"``, wrapped with
    period ``duration`` into ``[start, start + duration)``; for ``"clamp"`` returned as
    they are (the locator holds the ends)."""
    check_mode(mode)
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    if not np.all(np.isfinite(t)):
        raise MotionError("sample times must be finite")
    if mode == "loop" and duration > 0:
        t = start + np.mod(t - start, duration)
    return t


def locate(knots: NDArray, t: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """For times ``t``, the knot (frame or key) before, the one after and the fraction in
    between, with the ends held: ``(i0, i1, a)`` with ``t ~ knots[i0] + a * (knots[i1] -
    knots[i0])``, ``0 <= a <= 1``. ``knots`` is ``(K,)`` increasing."""
    k = knots.size
    if k == 0:
        raise MotionError("cannot sample a clip with no frames or keys")
    if k == 1:
        z = np.zeros(t.shape, dtype=np.int64)
        return z, z, np.zeros(t.shape)
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, k - 2)
    span = knots[i + 1] - knots[i]
    a = np.clip((t - knots[i]) / span, 0.0, 1.0)
    return i, i + 1, a


def posture_from_arrays(skeleton: Skeleton, arrays: PoseArrays, i: int = 0) -> Posture:
    """The :class:`~animkit.Posture` at index ``i`` of sampled arrays."""
    from .motion import Posture

    rot, root, tr, sc = arrays
    return Posture(
        skeleton, rot[i], root[i], None if tr is None else tr[i], None if sc is None else sc[i]
    )
