"""Built-in data, made by this project: a 21-joint humanoid and keyframed motions for it.

Everything works with no files::

    from animkit.data import load_default
    data = load_default()
    data.skeleton                    # the humanoid
    data.motions["walk"]             # a KeyframeMotion
    walk = data.motion("walk", fps=60)   # sampled to a Motion

``animkit.load("builtin:walk")`` and the command line (``animkit info builtin:walk``) reach the
same motions. :func:`load_character` adds the skinned body (a one-piece mesh of about 17,000
vertices with smooth automatic weights, :mod:`animkit.data.body_mesh`), and
:func:`load_rigid_character` the course's rigid-parts model (one capsule per bone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import KeyframeMotion, Motion, Posture
from ..skeleton import Skeleton
from ..skinning import Character, Mesh, SkinnedMesh, inverse_bind_matrices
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


def load_character() -> Character:
    """The built-in skinned character: humanoid skeleton, body mesh bound by bone-heat weights
    in the T-pose rest posture (its inverse bind frames), and the built-in keyframe motions."""
    from .body_mesh import load_body

    data = load_default()
    sk = data.skeleton
    body = load_body()
    mesh = Mesh.make(
        "body",
        body["vertices"].astype(np.float64),
        body["faces"].astype(np.int64),
        body["normals"].astype(np.float64),
        body["uvs"].astype(np.float64),
    )
    rest = Posture.rest(sk)
    joints = np.arange(len(sk))
    skin = SkinnedMesh.make(
        mesh,
        joints,
        inverse_bind_matrices(rest, joints),
        body["joint_indices"].astype(np.int64),
        body["joint_weights"].astype(np.float64),
        warn=False,  # stored as float32: sums are 1 to 1e-7
    )
    return Character(
        sk, [skin], rest=rest, motions=list(data.motions.values()), name="animkit_humanoid"
    )


def load_rigid_character() -> Character:
    """The course's rigid-parts model: one capsule per bone, each moving rigidly with its
    segment (one-influence skin), with the built-in motions."""
    from .rigid import rigid_parts

    data = load_default()
    sk = data.skeleton
    rest = Posture.rest(sk)
    return Character(
        sk,
        [rigid_parts(sk)],
        rest=rest,
        motions=list(data.motions.values()),
        name="animkit_humanoid_rigid",
    )
