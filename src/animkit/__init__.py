"""animkit: skeletal character animation.

The data model (:class:`Skeleton`, :class:`Posture`, :class:`Motion`, :class:`KeyframeMotion`),
rotations (:mod:`animkit.rotations`), forward kinematics (:mod:`animkit.kinematics`) and file
I/O (:func:`load`, :func:`save`).

Conventions: right-handed, Y-up; lengths in the file's units unless a ``scale`` is given; time
in seconds; quaternions ``(..., 4)`` as ``(w, x, y, z)``; every array function broadcasts over
leading dimensions.
"""

from __future__ import annotations

from . import (
    blending,
    body,
    contacts,
    deformation,
    editing,
    ik,
    interpolation,
    retarget,
    rotations,
    trajectory,
    transition,
)
from .action import Action
from .blending import BlendSpace, blend_motions
from .clip import Clip, PoseArrays
from .errors import (
    AnimkitError,
    AnimkitWarning,
    MotionError,
    ParseError,
    RotationError,
    SkeletonError,
)
from .io import load, load_motion, save
from .kinematics import SegmentFrames, forward_kinematics
from .motion import KeyframeMotion, Motion, Posture, Track
from .skeleton import EndSite, Joint, Segment, Skeleton
from .skinning import Material

__version__ = "0.1.0"

__all__ = [
    "Action",
    "AnimkitError",
    "AnimkitWarning",
    "BlendSpace",
    "Clip",
    "EndSite",
    "Joint",
    "KeyframeMotion",
    "Material",
    "Motion",
    "MotionError",
    "ParseError",
    "PoseArrays",
    "Posture",
    "RotationError",
    "Segment",
    "SegmentFrames",
    "Skeleton",
    "SkeletonError",
    "Track",
    "blend_motions",
    "blending",
    "body",
    "contacts",
    "deformation",
    "editing",
    "forward_kinematics",
    "ik",
    "interpolation",
    "load",
    "load_motion",
    "retarget",
    "rotations",
    "save",
    "trajectory",
    "transition",
]
