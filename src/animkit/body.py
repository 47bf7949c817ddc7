"""Which joints carry the body, and which links are real bones.

Files do not always put the body at joint 0. The Bandai Namco files keep a static
``joint_Root`` on the ground and move the pelvis through the translation of its child
``Hips``; glTF scenes often hang the skeleton under an ``Armature`` node. Facing,
trajectories, alignment and root motion take the frame of the joint that carries the body,
found once here, and drawing code draws only the rigid links as bones (a link whose length
changes from frame to frame, like ``joint_Root -> Hips``, is not a bone).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .skeleton import Skeleton

__all__ = ["body_root", "bone_links", "link_is_rigid"]

_RIGID_TOL = 1e-4  # a link is rigid when its length varies less than this fraction of height


def _parts(obj: Any) -> tuple[Skeleton, NDArray | None]:
    """Skeleton and the (F, J, 3) local translations (None: the offsets every frame)."""
    if isinstance(obj, Skeleton):
        return obj, None
    sk = obj.skeleton
    if not hasattr(obj, "translations") and hasattr(obj, "sample_arrays"):  # a keyframe clip
        n = max(int(np.floor(obj.duration * 30.0 + 0.5)) + 1, 2)
        return sk, obj.sample_arrays(obj.start_time + np.linspace(0, obj.duration, n)).translations
    tr = getattr(obj, "translations", None)
    if tr is not None and np.ndim(tr) == 2:  # a Posture: one frame tells nothing about change
        tr = None
    return sk, tr


def link_is_rigid(obj: Any) -> NDArray[np.bool_]:
    """``(J,)`` for each joint, whether the link from its parent is rigid: its local
    translation stays (within 1e-4 of the body's height) the same over the motion. A root's
    entry is ``False`` (it has no link). ``obj`` is a Motion, a Posture or a Skeleton (the
    last two: every link is rigid)."""
    sk, tr = _parts(obj)
    rigid = sk.parents >= 0
    if tr is not None and len(tr) > 1:
        tol = _RIGID_TOL * max(sk.height(), 1e-12)
        span = np.ptp(np.asarray(tr), axis=0).max(axis=-1)  # (J,)
        rigid = rigid & (span <= tol)
    return rigid


def body_root(obj: Any) -> int:
    """The index of the joint that carries the body.

    Starting at joint 0, go down while the joint has a single child whose link is not rigid
    (the child's translation is animated, as Bandai's ``Hips`` under a ground-level
    ``joint_Root``): the body is carried by the first joint where that stops. For the usual
    skeleton (the pelvis is the root) this is 0.
    """
    sk, _ = _parts(obj)
    rigid = link_is_rigid(obj)
    children: list[list[int]] = [[] for _ in range(len(sk))]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)
    j = 0
    while len(children[j]) == 1 and not rigid[children[j][0]]:
        j = children[j][0]
    return j


def bone_links(obj: Any) -> NDArray[np.int64]:
    """``(B, 2)`` ``(parent, child)`` joint index pairs to draw as bones: every rigid link
    (see :func:`link_is_rigid`). End sites are not included (they are always rigid)."""
    sk, _ = _parts(obj)
    rigid = link_is_rigid(obj)
    child = np.nonzero(rigid)[0]
    return np.stack([sk.parents[child], child], axis=1).astype(np.int64).reshape(-1, 2)
