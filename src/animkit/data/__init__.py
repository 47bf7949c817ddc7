"""Built-in data, made by this project: a 21-joint humanoid and keyframed motions for it.

Everything works with no files::

    from animkit.data import load_default
    data = load_default()
    data.skeleton                    # the humanoid
    data.motions["walk"]             # a KeyframeMotion
    walk = data.motion("walk", fps=60)   # sampled to a Motion

``animkit.load("builtin:walk")`` and the command line (``animkit info builtin:walk``) reach the
same motions.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..motion import KeyframeMotion, Motion
from ..skeleton import Skeleton
from .humanoid import humanoid_skeleton
from .motions import MOTION_NAMES, keyframe_motion

__all__ = ["MOTION_NAMES", "BuiltinData", "builtin_motion", "humanoid_skeleton", "load_default"]


@dataclass(frozen=True, eq=False)
class BuiltinData:
    """The built-in character: its skeleton and keyframe motions (by name)."""

    skeleton: Skeleton
    motions: dict[str, KeyframeMotion]

    def motion(self, name: str, fps: float = 30.0) -> Motion:
        """Keyframe motion ``name`` sampled at ``fps``."""
        try:
            km = self.motions[name]
        except KeyError:
            raise KeyError(f"no built-in motion {name!r}; choose from {MOTION_NAMES}") from None
        return km.to_motion(fps)


def load_default() -> BuiltinData:
    """A fresh copy of the built-in humanoid and all its motions."""
    sk = humanoid_skeleton()
    return BuiltinData(sk, {name: keyframe_motion(name, sk) for name in MOTION_NAMES})


def builtin_motion(name: str, fps: float = 30.0) -> Motion:
    """One built-in motion sampled at ``fps`` (``name`` as in :data:`MOTION_NAMES`)."""
    from ..errors import ParseError

    if name not in MOTION_NAMES:
        raise ParseError(
            f"no built-in motion {name!r}; choose from {', '.join(MOTION_NAMES)}",
            f"builtin:{name}",
        )
    return keyframe_motion(name, humanoid_skeleton()).to_motion(fps)
