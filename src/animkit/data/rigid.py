"""The course's rigid-parts body: one capsule per bone, each fixed to its segment."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..motion import Posture
from ..skeleton import Skeleton
from ..skinning import Mesh, SkinnedMesh, inverse_bind_matrices

__all__ = ["capsule", "rigid_parts"]


def capsule(
    a: NDArray, b: NDArray, radius: float, segments: int = 12, rings: int = 4
) -> tuple[NDArray, NDArray]:
    """Vertices and faces of a capsule from ``a`` to ``b`` (a cylinder with hemispherical ends)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 1e-9 else np.array([0.0, 1.0, 0.0])
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    # latitude rings: bottom hemisphere, top hemisphere
    lat = np.concatenate(
        [np.linspace(-np.pi / 2, 0, rings + 1), np.linspace(0, np.pi / 2, rings + 1)]
    )
    base = np.concatenate([np.zeros(rings + 1), np.full(rings + 1, length)])
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring_pts = []
    for la, h in zip(lat, base, strict=True):
        r = radius * np.cos(la)
        off = h + radius * np.sin(la)
        ring_pts.append(a + off * z + r * (np.cos(phi)[:, None] * x + np.sin(phi)[:, None] * y))
    verts = np.concatenate(ring_pts)
    faces = []
    n = segments
    for i in range(len(ring_pts) - 1):
        for k in range(n):
            p0 = i * n + k
            p1 = i * n + (k + 1) % n
            q0 = p0 + n
            q1 = p1 + n
            faces += [(p0, p1, q1), (p0, q1, q0)]
    return verts, np.asarray(faces, dtype=np.int64)


_RADIUS = {
    "pelvis": 0.1,
    "spine": 0.11,
    "chest": 0.12,
    "neck": 0.05,
    "head": 0.09,
    "clavicle": 0.04,
    "upper_arm": 0.045,
    "forearm": 0.035,
    "hand": 0.03,
    "thigh": 0.07,
    "shin": 0.05,
    "foot": 0.04,
    "toes": 0.03,
}


def _radius(name: str) -> float:
    for key, r in _RADIUS.items():
        if name.endswith(key):
            return r
    return 0.04


def rigid_parts(skeleton: Skeleton) -> SkinnedMesh:
    """One capsule per bone (joint to child joint or end site), rigidly bound to its segment,
    in the rest pose (bind space = world at rest)."""
    rest = skeleton.rest_positions()
    es = skeleton.rest_end_site_positions()
    verts, faces, owner = [], [], []
    count = 0
    for j in range(len(skeleton)):
        targets = [rest[c] for c in skeleton.children(j)]
        targets += [es[e] for e, p in enumerate(skeleton.end_site_parents) if p == j]
        for t in targets:
            if np.linalg.norm(t - rest[j]) < 1e-6:
                continue
            v, f = capsule(rest[j], t, _radius(skeleton.names[j]))
            verts.append(v)
            faces.append(f + count)
            owner.append(np.full(len(v), j))
            count += len(v)
    v = np.concatenate(verts)
    f = np.concatenate(faces)
    mesh = Mesh.make("rigid_parts", v, f)
    mesh = mesh.with_normals()
    joints = np.arange(len(skeleton))
    return SkinnedMesh.make(
        mesh,
        joints,
        inverse_bind_matrices(Posture.rest(skeleton), joints),
        np.concatenate(owner)[:, None],
        np.ones((len(v), 1)),
    )
