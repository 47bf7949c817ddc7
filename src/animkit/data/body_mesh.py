"""The built-in character's body: a one-piece skinned mesh generated from the humanoid skeleton.

The generator, all in numpy/scipy:

1. **Shape**: a signed distance field of the body in the rest (T-)pose, the smooth union of
   ellipsoids (pelvis, abdomen, chest, head), round cones along the limbs, rounded boxes for the
   feet and flattened ellipsoids for the hands.
2. **Surface**: *surface nets* on a regular grid (one vertex per cell the surface crosses, at
   the mean of its edge crossings; one quad per grid edge with a sign change), quads split along
   their shorter diagonal, the largest connected piece kept, vertices smoothed (Taubin) and
   projected back onto the surface with Newton steps along the field's gradient. Normals are
   the normalised gradient.
3. **Weights**: *bone heat* (Baran & Popovic 2007, Pinocchio): for every bone solve
   ``(L + M H) w = M H p`` on the mesh, with ``L`` the cotangent Laplacian, ``M`` the vertex
   areas, ``H = 1 / d^2`` the inverse squared distance to the nearest bone and ``p`` the
   indicator of the vertices that bone is nearest to. One sparse factorisation serves all bones.
   The result is smooth across joints; each vertex keeps its 4 largest weights.

``python -m animkit.data.body_mesh`` writes ``humanoid_body.npz`` next to this file; the
package ships that file so nothing is generated at run time (:func:`load_body`). A test
regenerates it and compares.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .humanoid import humanoid_skeleton

__all__ = ["BODY_FILE", "GENERATOR_VERSION", "generate_body", "load_body"]

GENERATOR_VERSION = 1
BODY_FILE = Path(__file__).with_name("humanoid_body.npz")
VOXEL = 0.0115  # metres: about 15,000 vertices
MAX_INFLUENCES = 4


# ----------------------------------------------------------------------------- distance field


def _ellipsoid(p: NDArray, c, r) -> NDArray:
    q = (p - np.asarray(c)) / np.asarray(r)
    k0 = np.linalg.norm(q, axis=-1)
    k1 = np.linalg.norm(q / np.asarray(r), axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _round_cone(p: NDArray, a, b, ra: float, rb: float) -> NDArray:
    """Distance to the convex hull of two spheres (a, ra) and (b, rb) (Quilez)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ba = b - a
    l2 = float(ba @ ba)
    rr = ra - rb
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = p - a
    y = pa @ ba
    z = y - l2
    x2v = pa * l2 - y[:, None] * ba
    x2 = np.einsum("ij,ij->i", x2v, x2v)
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d_a = np.sqrt(x2 + y2) * il2 - ra
    d_b = np.sqrt(x2 + z2) * il2 - rb
    d_m = (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - ra
    out = np.where(np.sign(z) * a2 * z2 > k, d_b, np.where(np.sign(y) * a2 * y2 < k, d_a, d_m))
    return out


def _round_box(p: NDArray, c, half, r: float) -> NDArray:
    q = np.abs(p - np.asarray(c)) - (np.asarray(half) - r)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return outside + inside - r


def _smin(a: NDArray, b: NDArray, k: float) -> NDArray:
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _side_parts(s: float) -> list:
    """Primitives of one side (s = +1 left, -1 right) as (kind, args, blend)."""
    x = 0.09 * s
    ax = s  # arm direction
    return [
        # leg
        ("cone", ((x, 0.88, 0.0), (x * 1.02, 0.48, 0.005), 0.075, 0.052), 0.02),
        ("ell", ((x * 1.05, 0.72, -0.008), (0.07, 0.15, 0.072)), 0.03),
        ("cone", ((x * 1.02, 0.48, 0.005), (x * 1.02, 0.10, -0.01), 0.05, 0.034), 0.02),
        ("ell", ((x * 1.02, 0.35, -0.025), (0.043, 0.10, 0.047)), 0.03),
        ("box", ((x * 1.02, 0.045, 0.065), (0.042, 0.04, 0.125), 0.028), 0.035),
        # arm
        ("cone", ((0.17 * ax, 1.385, -0.01), (0.46 * ax, 1.39, -0.01), 0.052, 0.04), 0.025),
        ("cone", ((0.46 * ax, 1.39, -0.01), (0.705 * ax, 1.39, -0.01), 0.04, 0.029), 0.015),
        ("ell", ((0.79 * ax, 1.387, -0.01), (0.085, 0.021, 0.044)), 0.02),
        ("cone", ((0.73 * ax, 1.382, 0.025), (0.79 * ax, 1.38, 0.06), 0.014, 0.011), 0.012),
        # shoulder / clavicle
        ("ell", ((0.14 * ax, 1.38, -0.01), (0.075, 0.06, 0.065)), 0.035),
        # buttock
        ("ell", ((0.07 * s, 0.90, -0.045), (0.085, 0.09, 0.07)), 0.03),
    ]


_CENTRE = [
    ("ell", ((0.0, 0.94, -0.005), (0.165, 0.11, 0.11)), 0.0),  # pelvis
    ("ell", ((0.0, 1.08, 0.0), (0.14, 0.13, 0.1)), 0.05),  # abdomen
    ("ell", ((0.0, 1.27, -0.005), (0.165, 0.16, 0.11)), 0.05),  # chest
    ("ell", ((0.0, 1.36, -0.01), (0.15, 0.06, 0.09)), 0.04),  # upper chest / trapezius
    ("cone", ((0.0, 1.38, -0.015), (0.0, 1.56, 0.005), 0.056, 0.05), 0.03),  # neck
    ("ell", ((0.0, 1.615, 0.015), (0.082, 0.105, 0.097)), 0.03),  # cranium
    ("ell", ((0.0, 1.55, 0.04), (0.058, 0.055, 0.06)), 0.03),  # jaw
    ("ell", ((0.0, 1.60, 0.105), (0.013, 0.022, 0.02)), 0.012),  # nose
]


def _parts() -> list:
    return _CENTRE + _side_parts(1.0) + _side_parts(-1.0)


def body_sdf(p: NDArray) -> NDArray:
    """Signed distance (metres, negative inside) of the rest-pose body at points ``(N, 3)``."""
    p = np.asarray(p, dtype=np.float64)
    d = None
    for kind, args, k in _parts():
        if kind == "ell":
            di = _ellipsoid(p, *args)
        elif kind == "cone":
            di = _round_cone(p, *args)
        else:
            di = _round_box(p, *args)
        d = di if d is None else (_smin(d, di, k) if k > 0 else np.minimum(d, di))
    return d


def _gradient(p: NDArray, h: float = 1e-4) -> NDArray:
    g = np.empty_like(p)
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        g[:, a] = (body_sdf(p + e) - body_sdf(p - e)) / (2 * h)
    return g


# ----------------------------------------------------------------------------- surface nets

_CORNERS = np.array([[i, j, k] for k in (0, 1) for j in (0, 1) for i in (0, 1)])
_EDGES = [
    (a, b)
    for a in range(8)
    for b in range(a + 1, 8)
    if np.abs(_CORNERS[a] - _CORNERS[b]).sum() == 1
]


def _surface_nets(f: NDArray, origin: NDArray, h: float) -> tuple[NDArray, NDArray]:
    """Vertices ``(V, 3)`` and quads ``(Q, 4)`` of the zero level of the grid ``f``."""
    nx, ny, nz = f.shape
    corner_vals = np.stack(
        [f[i : nx - 1 + i, j : ny - 1 + j, k : nz - 1 + k] for i, j, k in _CORNERS], axis=-1
    )  # (cx, cy, cz, 8)
    inside = corner_vals < 0
    active = inside.any(-1) & ~inside.all(-1)
    cells = np.argwhere(active)
    vals = corner_vals[active]  # (V, 8)
    acc = np.zeros((len(cells), 3))
    cnt = np.zeros(len(cells))
    for a, b in _EDGES:
        fa, fb = vals[:, a], vals[:, b]
        cross = (fa < 0) != (fb < 0)
        t = np.where(cross, fa / np.where(cross, fa - fb, 1.0), 0.0)
        pa, pb = _CORNERS[a], _CORNERS[b]
        pos = pa + t[:, None] * (pb - pa)
        acc += np.where(cross[:, None], pos, 0.0)
        cnt += cross
    verts = origin + (cells + acc / cnt[:, None]) * h
    cell_id = -np.ones(active.shape, dtype=np.int64)
    cell_id[active] = np.arange(len(cells))
    quads = []
    for axis in range(3):
        # grid edges along `axis` from point p to p + e_axis with a sign change
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[axis] = slice(0, -1)
        sl1[axis] = slice(1, None)
        a0 = f[tuple(sl0)] < 0
        a1 = f[tuple(sl1)] < 0
        change = a0 != a1
        u, v = [ax for ax in range(3) if ax != axis]
        pts = np.argwhere(change)
        # the four cells around the edge: offsets 0/-1 in the two other axes
        ok = (
            (pts[:, u] >= 1)
            & (pts[:, v] >= 1)
            & (pts[:, u] < f.shape[u] - 1)
            & (pts[:, v] < f.shape[v] - 1)
        )
        pts = pts[ok]
        flip = a0[tuple(pts.T)]  # inside at the low end: surface faces +axis
        ring = []
        for du, dv in ((-1, -1), (0, -1), (0, 0), (-1, 0)):
            c = pts.copy()
            c[:, u] += du
            c[:, v] += dv
            ring.append(cell_id[tuple(c.T)])
        q = np.stack(ring, axis=1)
        # orientation: (u, v, axis) right-handed order gives +axis normal for this ring
        sign = 1 if (u, v) in ((0, 1), (1, 2), (2, 0)) else -1
        q = np.where(((flip) == (sign > 0))[:, None], q, q[:, ::-1])
        quads.append(q[(q >= 0).all(axis=1)])
    return verts, np.concatenate(quads)


def _triangulate(verts: NDArray, quads: NDArray) -> NDArray:
    d02 = np.linalg.norm(verts[quads[:, 0]] - verts[quads[:, 2]], axis=-1)
    d13 = np.linalg.norm(verts[quads[:, 1]] - verts[quads[:, 3]], axis=-1)
    a = np.where((d02 <= d13)[:, None], quads[:, [0, 1, 2]], quads[:, [0, 1, 3]])
    b = np.where((d02 <= d13)[:, None], quads[:, [0, 2, 3]], quads[:, [1, 2, 3]])
    return np.concatenate([a, b])


def _largest_piece(verts: NDArray, faces: NDArray) -> tuple[NDArray, NDArray]:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(verts)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _ncomp, labels = connected_components(g, directed=False)
    keep_label = np.bincount(labels[faces[:, 0]]).argmax()
    keep = labels == keep_label
    remap = -np.ones(n, dtype=np.int64)
    remap[keep] = np.arange(keep.sum())
    faces = remap[faces]
    faces = faces[(faces >= 0).all(axis=1)]
    return verts[keep], faces


def _adjacency(n: int, faces: NDArray):
    from scipy.sparse import coo_matrix

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    a = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    a.data[:] = 1.0
    deg = np.asarray(a.sum(axis=1)).ravel()
    return a, deg


def _smooth_and_project(verts: NDArray, faces: NDArray, iterations: int = 6) -> NDArray:
    a, deg = _adjacency(len(verts), faces)
    v = verts.copy()
    for _ in range(iterations):
        for lam in (0.5, -0.53):  # Taubin: smooth without shrinking
            v = v + lam * (a @ v / deg[:, None] - v)
    for _ in range(4):  # Newton steps onto the zero level
        d = body_sdf(v)
        g = _gradient(v)
        v = v - (d / np.maximum(np.einsum("ij,ij->i", g, g), 1e-12))[:, None] * g
    return v


# ----------------------------------------------------------------------------- weights


def _cotan_laplacian(verts: NDArray, faces: NDArray):
    """Stiffness matrix L (positive semi-definite) and lumped vertex areas."""
    from scipy.sparse import coo_matrix

    n = len(verts)
    rows, cols, vals = [], [], []
    area = np.zeros(n)
    for k in range(3):
        i, j, o = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        u = verts[i] - verts[o]
        w = verts[j] - verts[o]
        cot = np.einsum("ij,ij->i", u, w) / np.maximum(
            np.linalg.norm(np.cross(u, w), axis=-1), 1e-12
        )
        cot = np.clip(cot, -10.0, 1e3)
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [-0.5 * cot, -0.5 * cot, 0.5 * cot, 0.5 * cot]
    tri_area = 0.5 * np.linalg.norm(
        np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]),
        axis=-1,
    )
    for k in range(3):
        np.add.at(area, faces[:, k], tri_area / 3.0)
    lap = coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    return lap, area


def _bone_segments(skeleton) -> list[tuple[int, NDArray, NDArray]]:
    rest = skeleton.rest_positions()
    es = skeleton.rest_end_site_positions()
    segs = []
    for j in range(len(skeleton)):
        for c in skeleton.children(j):
            segs.append((j, rest[j], rest[c]))
        for e, p in enumerate(skeleton.end_site_parents):
            if p == j:
                segs.append((j, rest[j], es[e]))
    return segs


def _point_segment_distance(p: NDArray, a: NDArray, b: NDArray) -> NDArray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=-1)


def bone_heat_weights(verts: NDArray, faces: NDArray, skeleton) -> tuple[NDArray, NDArray]:
    """``(V, K)`` joint indices and weights by bone heat diffusion (see the module doc)."""
    from scipy.sparse import diags
    from scipy.sparse.linalg import splu

    nj = len(skeleton)
    d = np.full((len(verts), nj), np.inf)
    for j, a, b in _bone_segments(skeleton):
        d[:, j] = np.minimum(d[:, j], _point_segment_distance(verts, a, b))
    nearest = d.argmin(axis=1)
    dmin = np.maximum(d[np.arange(len(verts)), nearest], 1e-3)
    lap, area = _cotan_laplacian(verts, faces)
    heat = area / dmin**2
    lu = splu((lap + diags(heat)).tocsc())
    rhs = np.zeros((len(verts), nj))
    rhs[np.arange(len(verts)), nearest] = heat
    w = np.clip(lu.solve(rhs), 0.0, 1.0)
    w[w < 1e-3] = 0.0
    order = np.argsort(-w, axis=1)[:, :MAX_INFLUENCES]
    wk = np.take_along_axis(w, order, axis=1)
    s = wk.sum(axis=1, keepdims=True)
    none = s[:, 0] <= 0
    wk[none, 0] = 1.0
    order[none, 0] = nearest[none]
    wk = wk / wk.sum(axis=1, keepdims=True)
    return order.astype(np.int64), wk


# ----------------------------------------------------------------------------- assembly


def generate_body(voxel: float = VOXEL) -> dict[str, NDArray]:
    """Generate the body mesh and its weights (arrays: vertices, faces, normals, uvs,
    joint_indices, joint_weights)."""
    lo = np.array([-0.95, -0.03, -0.2])
    hi = np.array([0.95, 1.77, 0.27])
    n = np.ceil((hi - lo) / voxel).astype(int) + 1
    axes = [lo[a] + np.arange(n[a]) * voxel for a in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    f = body_sdf(grid).reshape(tuple(n))
    verts, quads = _surface_nets(f, lo, voxel)
    faces = _triangulate(verts, quads)
    verts, faces = _largest_piece(verts, faces)
    verts = _smooth_and_project(verts, faces)
    g = _gradient(verts)
    normals = g / np.linalg.norm(g, axis=-1, keepdims=True)
    # faces should wind counter-clockwise seen from outside (normal agreement)
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    if np.mean(np.einsum("ij,ij->i", fn, normals[faces[:, 0]])) < 0:
        faces = faces[:, ::-1]
    mn, mx = verts.min(axis=0), verts.max(axis=0)
    uvs = np.stack(
        [(verts[:, 0] - mn[0]) / (mx[0] - mn[0]), (verts[:, 1] - mn[1]) / (mx[1] - mn[1])], axis=1
    )
    idx, w = bone_heat_weights(verts, faces, humanoid_skeleton())
    return {
        "vertices": verts.astype(np.float32),
        "faces": faces.astype(np.int32),
        "normals": normals.astype(np.float32),
        "uvs": uvs.astype(np.float32),
        "joint_indices": idx.astype(np.uint8),
        "joint_weights": w.astype(np.float32),
        "version": np.array(GENERATOR_VERSION),
        "voxel": np.array(voxel),
    }


def load_body() -> dict[str, NDArray]:
    """The shipped body mesh arrays (see :func:`generate_body`)."""
    with np.load(BODY_FILE) as z:
        return {k: z[k] for k in z.files}


def main(argv: list[str] | None = None) -> int:
    out = Path(argv[0]) if argv else BODY_FILE
    data = generate_body()
    tmp = out.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **data)
    os.replace(tmp, out)
    print(f"wrote {out}: {len(data['vertices'])} vertices, {len(data['faces'])} triangles")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
