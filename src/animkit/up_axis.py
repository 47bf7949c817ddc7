"""Which way is up in a motion file: :func:`detect_up`.

Files disagree: most BVH and glTF are Y-up, MakeHuman exports are Z-up, some tools write X-up
or upside-down data. The rule here looks at the body, not at the numbers' sizes:

* the head (and upper body) is above the hips, the feet below: the direction from the feet to
  the head, over the sampled frames (or the rest pose when there are none), points up;
* the feet stay near one ground plane: along the up axis the feet are the lowest part of the
  body in most frames.

Head and feet are found by joint names (``head``, ``neck``; ``foot``, ``toe``, ``ankle``...) or,
for unnamed rigs, by the hierarchy (the first joint with a pair of alike child chains, the
legs, and another, the spine, that again branches into a pair, the arms, and one more chain,
the neck and head). When the cues are weak or disagree (a chain, a cylinder, a body lying down),
the answer is ``None``: a confident wrong answer would lay a file flat.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .skeleton import Skeleton

if TYPE_CHECKING:
    from .motion import KeyframeMotion, Motion, Posture
    from .skinning import Character

    Body = Motion | KeyframeMotion | Posture | Character | Skeleton
else:
    Body = Any

__all__ = ["detect_up", "up_cues"]

_AXES = "xyz"
_HEAD = re.compile(r"head|skull", re.IGNORECASE)
_NECK = re.compile(r"neck", re.IGNORECASE)
_FEET = re.compile(r"foot|feet|toe|ankle|heel", re.IGNORECASE)
_MAX_FRAMES = 64
#: the up component must carry this share of the feet-to-head direction (cos 60 degrees: a
#: four-legged body's head is as far forward as it is up)
_MIN_SHARE_FOUR_LEGS = 0.5
#: ... and in this share of the frames the head must be above the feet along it
_MIN_FRAMES_ABOVE = 0.9
#: mean height of the lowest foot above the body's lowest point, as a share of its height
_MAX_FOOT_LIFT = 0.2


def _positions(obj: Body, max_frames: int = _MAX_FRAMES) -> tuple[Skeleton, NDArray[np.float64]]:
    """``(F, N, 3)`` world positions of joints then end sites over (up to ``max_frames``)
    evenly spread frames of a Motion, KeyframeMotion, Posture, Character or Skeleton."""
    from .motion import KeyframeMotion, Motion, Posture

    if isinstance(obj, Skeleton):
        pos = np.concatenate([obj.rest_positions(), obj.rest_end_site_positions()])
        return obj, pos[None]
    if hasattr(obj, "rest_posture") and hasattr(obj, "motions"):  # a Character
        obj = obj.motions[0] if obj.motions else obj.rest_posture
    if isinstance(obj, KeyframeMotion):
        obj = obj.to_motion(None)
    if isinstance(obj, Posture):
        sk = obj.skeleton
        pos = np.concatenate([obj.joint_positions(), obj.end_site_positions()])
        return sk, pos[None]
    if not isinstance(obj, Motion):
        raise TypeError(f"detect_up needs a Motion, Posture, Character or Skeleton, not {obj!r}")
    sk = obj.skeleton
    if obj.num_frames == 0:
        return _positions(sk, max_frames)
    step = max(1, -(-obj.num_frames // max(1, int(max_frames))))
    m = obj[::step] if step > 1 else obj
    pos = np.concatenate([m.joint_positions(), m.end_site_positions()], axis=1)
    return sk, pos


def _subtree_shape(sk: Skeleton, j: int) -> tuple:
    """A signature of the subtree under ``j`` (ignores names): alike limbs compare equal."""
    kids = sk.children(j)
    return (len(kids), tuple(sorted(_subtree_shape(sk, c) for c in kids)))


def _leaf_below(sk: Skeleton, j: int) -> int:
    """The deepest joint of the subtree under ``j`` (first in joint order among equals)."""
    best, depth = j, 0
    stack = [(j, 0)]
    while stack:
        n, d = stack.pop()
        if d > depth or (d == depth and n < best):
            best, depth = n, d
        stack.extend((c, d + 1) for c in sk.children(n))
    return best


def _split_pair(sk: Skeleton, j: int) -> tuple[list[int], list[int]]:
    """Children of ``j`` in alike pairs (limbs) and the others."""
    kids = list(sk.children(j))
    shapes = [_subtree_shape(sk, c) for c in kids]
    paired = [c for c, s in zip(kids, shapes, strict=True) if shapes.count(s) == 2]
    return paired, [c for c in kids if c not in paired]


def _topology_cues(sk: Skeleton) -> tuple[list[int], list[int]] | None:
    """(head joints, feet joints) of a biped or quadruped rig from its hierarchy alone."""
    for pelvis in range(len(sk)):
        legs, rest = _split_pair(sk, pelvis)
        if len(legs) != 2 or not rest:
            continue
        spine = max(rest, key=lambda c: len(sk.descendants(c)))
        node = spine
        # walk up the spine to the branch with the arms (or front legs), then up the neck
        while True:
            arms, others = _split_pair(sk, node)
            if len(arms) == 2 and others:
                break
            kids = sk.children(node)
            if len(kids) != 1:
                return None
            node = kids[0]
        neck = max(others, key=lambda c: len(sk.descendants(c)))
        head = _leaf_below(sk, neck)
        feet = [_leaf_below(sk, c) for c in legs]
        return [head], feet
    return None


def _name_cues(sk: Skeleton) -> tuple[list[int], list[int]] | None:
    names = sk.names
    head = [i for i, n in enumerate(names) if _HEAD.search(n)]
    if not head:
        head = [i for i, n in enumerate(names) if _NECK.search(n)]
    feet = [i for i, n in enumerate(names) if _FEET.search(n)]
    if not head or not feet or set(head) & set(feet):
        return None
    return head, feet


def up_cues(obj: Body) -> dict[str, Any]:
    """The evidence :func:`detect_up` weighs, for reports and tests.

    Returns a dict with ``direction`` (``(3,)`` mean unit feet-to-head vector or ``None``),
    ``share`` (largest absolute component of it), ``above`` (share of frames with the head
    above the feet along the best axis), ``foot_lift`` (mean height of the lowest foot above
    the body's lowest point, in body heights), ``source`` (``"names"``, ``"hierarchy"`` or
    ``None``), ``head`` and ``feet`` (the joint indices used, empty when none were found) and
    ``up`` (the answer).
    """
    sk, pos = _positions(obj)
    out: dict[str, Any] = {
        "direction": None,
        "share": 0.0,
        "above": 0.0,
        "foot_lift": None,
        "source": None,
        "head": [],
        "feet": [],
        "up": None,
    }
    cues = _name_cues(sk)
    out["source"] = "names" if cues else None
    if cues is None:
        cues = _topology_cues(sk)
        out["source"] = "hierarchy" if cues else None
    if cues is None:
        return out
    head, feet = cues
    out.update(head=list(head), feet=list(feet))
    v = pos[:, head].mean(axis=1) - pos[:, feet].mean(axis=1)  # (F, 3)
    length = np.linalg.norm(v, axis=1)
    ok = length > 1e-9 * max(1.0, float(np.abs(pos).max()))
    if not np.any(ok):
        return out
    d = (v[ok] / length[ok, None]).mean(axis=0)
    if np.linalg.norm(d) < 1e-9:
        return out
    d = d / np.linalg.norm(d)
    out["direction"] = d
    out["share"] = float(np.abs(d).max())
    passed = []
    for axis in np.argsort(-np.abs(d)):
        axis = int(axis)
        if abs(d[axis]) < _MIN_SHARE_FOUR_LEGS:
            break
        sign = 1.0 if d[axis] > 0 else -1.0
        h = pos[..., axis] * sign  # (F, N) heights along the candidate up
        above = float(np.mean(v[:, axis] * sign > 0))
        extent = h.max(axis=1) - h.min(axis=1)
        good = extent > 0
        if not np.any(good):
            continue
        lift = float(np.mean((h[good][:, feet].min(axis=1) - h[good].min(axis=1)) / extent[good]))
        if out["foot_lift"] is None:
            out.update(above=above, foot_lift=lift)
        if above >= _MIN_FRAMES_ABOVE and lift <= _MAX_FOOT_LIFT:
            passed.append((axis, sign, above, lift))
    if len(passed) == 1:
        axis, sign, above, lift = passed[0]
        out.update(above=above, foot_lift=lift, up=("-" if sign < 0 else "") + _AXES[axis])
    return out


def detect_up(motion: Body) -> str | None:
    """The up axis of a motion's data: ``"y"``, ``"z"``, ``"x"``, ``"-y"``, ``"-z"`` or
    ``"-x"``, or ``None`` when the body does not say clearly.

    Args:
        motion: a :class:`~animkit.Motion` (up to 64 evenly spread frames are looked at), a
            :class:`~animkit.KeyframeMotion`, a :class:`~animkit.Posture`, a
            :class:`~animkit.Character` (its first motion, else its rest posture) or a
            :class:`~animkit.Skeleton` (its rest pose).

    The answer is the signed axis nearest the mean direction from the feet to the head, kept
    only when that direction is within about 37 degrees of the axis, the head is above the
    feet in at least 90% of the frames, and the feet are the lowest part of the body (on
    average within 20% of the body's height of its lowest point). Head and feet come from
    joint names, or from the hierarchy for unnamed rigs; a skeleton with neither (a chain, a
    prop) gives ``None``.
    """
    return up_cues(motion)["up"]
