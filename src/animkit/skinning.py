"""The one-skin model: a skeleton, meshes bound to its joints by weights, and skinning.

* :class:`Mesh`: triangle geometry (vertices, faces, normals, UVs).
* :class:`SkinnedMesh`: a mesh plus its skin: the joints it is bound to, their inverse bind
  matrices (the inverse of each joint's world frame in the bind posture) and per-vertex
  influences stored sparsely as ``(V, K)`` bone indices and weights (K bounded: 4, 8, ...).
* :class:`Character`: a skeleton, its meshes, its rest (bind) posture and its motions.

Skinning a vertex ``v`` with influences ``(b_k, w_k)`` in a posture with world joint frames
``W`` (``(3, 4)`` affine, from :mod:`animkit.kinematics`)::

    M_b = W[joints[b]] @ inverse_bind[b]
    LBS:  v' = sum_k w_k M_{b_k} v                    (linear blend skinning)
    DQS:  v' = DQ(normalize(sum_k +-w_k dq(M_{b_k}))) v    (dual quaternions, rigid part)

The batched functions take bone matrices for any number of frames and run a compiled loop over
all of them in one call (a whole clip: ``(F, B, 3, 4)`` bones give ``(F, V, 3)`` vertices).
:func:`lbs_batch` is the alternative formulation as one dense matrix product (the weights times
the per-frame bone matrices), used for float32 output.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels, kinematics
from ._arrays import frozen
from .errors import AnimkitError, AnimkitWarning, MotionError
from .motion import KeyframeMotion, Motion, Posture
from .rotations import matrix_to_quat, quat_conjugate, quat_mul
from .skeleton import Skeleton

__all__ = [
    "Character",
    "Material",
    "Mesh",
    "SkinnedMesh",
    "SkinningError",
    "bone_matrices",
    "dual_quaternion_skinning",
    "dual_quaternions",
    "inverse_bind_matrices",
    "lbs_batch",
    "lbs_batch_planar",
    "linear_blend_skinning",
    "match_joint_names",
    "normalize_weights",
    "vertex_normals",
]

Method = Literal["lbs", "dqs"]
_BATCH_FRAMES = 8  # from this many frames on, float32 LBS runs as one matrix product


class SkinningError(AnimkitError, ValueError):
    """Inconsistent skinning data (indices out of range, bad weights, wrong shapes)."""


def _ro(a: ArrayLike, dtype, shape_tail: tuple[int, ...] | None, what: str) -> NDArray:
    shape = None if shape_tail is None else (None, *shape_tail)
    return frozen(a, shape, what, dtype=dtype, error=SkinningError)


def vertex_normals(vertices: ArrayLike, faces: ArrayLike) -> NDArray[np.float64]:
    """``(V, 3)`` unit vertex normals: area-weighted sums of face normals (zero-area
    neighbourhoods give ``(0, 1, 0)``)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = np.zeros_like(v)
    if f.size:
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        for k in range(3):
            np.add.at(n, f[:, k], fn)
    ln = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.where(ln > 1e-30, n / np.where(ln > 1e-30, ln, 1.0), np.array([0.0, 1.0, 0.0]))


@dataclass(frozen=True, eq=False)
class Material:
    """A mesh's surface colour (glTF's metallic-roughness ``baseColor`` only).

    Attributes:
        name: the material's name (``""`` when the file gives none).
        base_color: ``(4,)`` float RGBA in 0..1, linear (glTF ``baseColorFactor``; multiplies
            the texture).
        texture: ``(H, W, 4)`` uint8 RGBA base colour texture (sRGB-encoded, as stored in the
            image; row 0 is the top of the image) or ``None``. Sample it at a vertex's
            ``Mesh.uvs`` ``(u, v)`` as pixel ``(v * H, u * W)``: glTF's UV origin is the
            top-left corner.
    """

    name: str
    base_color: NDArray[np.float64]
    texture: NDArray[np.uint8] | None = None

    @staticmethod
    def make(
        name: str = "",
        base_color: ArrayLike = (1.0, 1.0, 1.0, 1.0),
        texture: ArrayLike | None = None,
    ) -> Material:
        """A validated, read-only material (``texture`` may be ``(H, W, 3)`` RGB: alpha 255 is
        added)."""
        c = np.array(base_color, dtype=np.float64).reshape(-1)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise SkinningError(f"material {name!r}: base_color must be 4 finite numbers (RGBA)")
        c = np.clip(c, 0.0, 1.0)
        c.setflags(write=False)
        tex = None
        if texture is not None:
            tex = np.asarray(texture)
            if tex.ndim != 3 or tex.shape[2] not in (3, 4) or tex.shape[0] < 1 or tex.shape[1] < 1:
                raise SkinningError(
                    f"material {name!r}: texture must be (H, W, 4) RGBA, got {tex.shape}"
                )
            if tex.dtype != np.uint8:
                raise SkinningError(f"material {name!r}: texture must be uint8, got {tex.dtype}")
            if tex.shape[2] == 3:
                tex = np.concatenate([tex, np.full((*tex.shape[:2], 1), 255, np.uint8)], axis=2)
            tex = np.array(tex, copy=True)
            tex.setflags(write=False)
        return Material(str(name), c, tex)


@dataclass(frozen=True, eq=False)
class Mesh:
    """Triangle geometry.

    Attributes:
        name: a label.
        vertices: ``(V, 3)`` positions.
        faces: ``(T, 3)`` vertex indices of each triangle (counter-clockwise = front).
        normals: ``(V, 3)`` unit normals or ``None``.
        uvs: ``(V, 2)`` texture coordinates or ``None`` (glTF convention: ``(0, 0)`` is the
            texture's top-left corner, ``v`` grows downwards).
        material: the surface colour and texture, or ``None`` (draw in a default colour).
    """

    name: str
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    normals: NDArray[np.float64] | None = None
    uvs: NDArray[np.float64] | None = None
    material: Material | None = None

    @staticmethod
    def make(
        name: str,
        vertices: ArrayLike,
        faces: ArrayLike,
        normals: ArrayLike | None = None,
        uvs: ArrayLike | None = None,
        material: Material | None = None,
    ) -> Mesh:
        """A validated, read-only mesh."""
        v = _ro(vertices, np.float64, (3,), f"mesh {name!r} vertices")
        f = _ro(
            np.asarray(faces).reshape(-1, 3) if np.size(faces) else np.zeros((0, 3)),
            np.int64,
            (3,),
            f"mesh {name!r} faces",
        )
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise SkinningError(f"mesh {name!r}: face index out of range for {len(v)} vertices")
        n = None if normals is None else _ro(normals, np.float64, (3,), f"mesh {name!r} normals")
        t = None if uvs is None else _ro(uvs, np.float64, (2,), f"mesh {name!r} uvs")
        for what, arr in (("normals", n), ("uvs", t)):
            if arr is not None and len(arr) != len(v):
                raise SkinningError(f"mesh {name!r}: {len(arr)} {what} for {len(v)} vertices")
        if material is not None and not isinstance(material, Material):
            raise SkinningError(f"mesh {name!r}: material must be a Material or None")
        return Mesh(str(name), v, f, n, t, material)

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    def with_normals(self) -> Mesh:
        """This mesh with normals computed from the faces where it has none."""
        if self.normals is not None:
            return self
        return Mesh.make(
            self.name,
            self.vertices,
            self.faces,
            vertex_normals(self.vertices, self.faces),
            self.uvs,
            self.material,
        )

    def bounds(self) -> tuple[NDArray, NDArray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def normalize_weights(
    indices: ArrayLike,
    weights: ArrayLike,
    *,
    what: str = "weights",
    tol: float = 2e-3,
    warn: bool = True,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Validated influences with each vertex's weights scaled to sum 1.

    Rows are sorted by decreasing weight. A warning (``AnimkitWarning``) says how many vertices
    had sums off by more than ``tol`` (files often store unnormalised weights; three.js and
    Blender renormalise too). A vertex with no weight at all is bound to its first listed bone.
    """
    idx = np.asarray(indices)
    w = np.asarray(weights, dtype=np.float64)
    if idx.shape != w.shape or idx.ndim != 2:
        raise SkinningError(
            f"{what}: indices {idx.shape} and weights {w.shape} must be (V, K) alike"
        )
    if not np.all(np.isfinite(w)):
        v = int(np.argwhere(~np.isfinite(w))[0, 0])
        raise SkinningError(f"{what}: non-finite weight at vertex {v}")
    if np.any(w < 0):
        v = int(np.argwhere(w < 0)[0, 0])
        raise SkinningError(f"{what}: negative weight at vertex {v}")
    idx = idx.astype(np.int64)
    s = w.sum(axis=1)
    off = np.abs(s - 1.0) > tol
    zero = s <= 0
    if warn and np.any(off):
        warnings.warn(
            f"{what}: {int(off.sum())} of {len(s)} vertices have weight sums from "
            f"{s[off].min():.3g} to {s[off].max():.3g}; renormalised to 1",
            AnimkitWarning,
            stacklevel=3,
        )
    if np.any(zero):
        w = w.copy()
        w[zero, 0] = 1.0
        s = np.where(zero, 1.0, s)
    w = w / s[:, None]
    order = np.argsort(-w, axis=1, kind="stable")
    idx = np.take_along_axis(idx, order, axis=1)
    w = np.take_along_axis(w, order, axis=1)
    idx = np.where(w > 0, idx, idx[:, :1])  # unused slots point at a valid bone
    return idx, w


@dataclass(frozen=True, eq=False)
class SkinnedMesh:
    """A mesh bound to skeleton joints.

    Attributes:
        mesh: the geometry, in the bind space the inverse bind matrices expect.
        joints: ``(B,)`` skeleton joint index of each bone of the skin.
        inverse_bind: ``(B, 4, 4)`` inverse bind matrices.
        bone_indices: ``(V, K)`` index into ``joints`` of each influence.
        bone_weights: ``(V, K)`` weights, each row summing to 1, largest first.
    """

    mesh: Mesh
    joints: NDArray[np.int64]
    inverse_bind: NDArray[np.float64]
    bone_indices: NDArray[np.int64]
    bone_weights: NDArray[np.float64]

    @staticmethod
    def make(
        mesh: Mesh,
        joints: ArrayLike,
        inverse_bind: ArrayLike,
        bone_indices: ArrayLike,
        bone_weights: ArrayLike,
        *,
        num_joints: int | None = None,
        warn: bool = True,
    ) -> SkinnedMesh:
        """A validated skinned mesh; weights are normalised (with a warning when they did not
        sum to 1)."""
        name = mesh.name
        j = _ro(np.asarray(joints).reshape(-1), np.int64, None, f"skin of {name!r} joints")
        if j.size == 0:
            raise SkinningError(f"skin of {name!r} has no joints")
        if num_joints is not None and (j.min() < 0 or j.max() >= num_joints):
            raise SkinningError(
                f"skin of {name!r}: joint index out of range for {num_joints} joints"
            )
        ibm = _ro(inverse_bind, np.float64, (4, 4), f"skin of {name!r} inverse bind matrices")
        if len(ibm) != len(j):
            raise SkinningError(
                f"skin of {name!r}: {len(ibm)} inverse bind matrices for {len(j)} joints"
            )
        idx, w = normalize_weights(
            bone_indices, bone_weights, what=f"mesh {name!r} weights", warn=warn
        )
        if len(idx) != mesh.num_vertices:
            raise SkinningError(
                f"mesh {name!r}: {len(idx)} weight rows for {mesh.num_vertices} vertices"
            )
        used = w > 0
        if np.any(used & ((idx < 0) | (idx >= len(j)))):
            v = int(np.argwhere(used & ((idx < 0) | (idx >= len(j))))[0, 0])
            raise SkinningError(
                f"mesh {name!r}: vertex {v} names bone {int(idx[v].max())} of a {len(j)}-bone skin"
            )
        idx.setflags(write=False)
        w.setflags(write=False)
        return SkinnedMesh(mesh, j, ibm, idx, w)

    @staticmethod
    def rigid(mesh: Mesh, joint: int) -> SkinnedMesh:
        """A mesh fixed to one segment: its vertices are in that segment's frame."""
        n = mesh.num_vertices
        return SkinnedMesh.make(
            mesh, [joint], np.eye(4)[None], np.zeros((n, 1), np.int64), np.ones((n, 1))
        )

    @property
    def name(self) -> str:
        return self.mesh.name

    @property
    def num_influences(self) -> int:
        return self.bone_indices.shape[1]

    def weight_matrix(self, num_joints: int) -> Any:
        """The ``(V, num_joints)`` sparse weight matrix (``scipy.sparse.csr_matrix``) with
        skeleton joints as columns."""
        from scipy.sparse import csr_matrix

        v, k = self.bone_indices.shape
        rows = np.repeat(np.arange(v), k)
        cols = self.joints[self.bone_indices].reshape(-1)
        m = csr_matrix((self.bone_weights.reshape(-1), (rows, cols)), shape=(v, num_joints))
        m.sum_duplicates()
        m.eliminate_zeros()
        return m


def inverse_bind_matrices(posture: Posture, joints: ArrayLike | None = None) -> NDArray[np.float64]:
    """``(B, 4, 4)`` inverse bind matrices of ``joints`` (default: all) computed from the world
    frames of ``posture`` (the course's rule: the initial posture is the bind posture)."""
    frames = kinematics.forward_kinematics(posture)
    m = frames.matrices
    if joints is not None:
        m = m[np.asarray(joints, dtype=np.int64)]
    return np.linalg.inv(m)


def _world_affine(skeleton: Skeleton, pose: Posture | Motion) -> NDArray[np.float64]:
    """``(..., J, 3, 4)`` world affine frames."""
    frames = kinematics.forward_kinematics(pose)
    return np.concatenate([frames.rotations, frames.positions[..., None]], axis=-1)


def bone_matrices(world: ArrayLike, skin: SkinnedMesh) -> NDArray[np.float64]:
    """``(..., B, 3, 4)`` skinning matrices ``W[joints] @ inverse_bind`` from world frames
    ``(..., J, 3, 4)``."""
    w = np.asarray(world, dtype=np.float64)[..., skin.joints, :, :]
    return _compose(w, skin.inverse_bind)


def _compose(w: NDArray, ibm: NDArray) -> NDArray:
    """(A | a) @ (I4) for affine (..., B, 3, 4) times (B, 4, 4) -> (..., B, 3, 4)."""
    return np.einsum("...bij,bjk->...bik", w[..., :3], ibm[:, :3, :]) + w[..., 3:4] * ibm[:, 3:4, :]


def _flat(bones: NDArray) -> tuple[NDArray, tuple[int, ...]]:
    lead = bones.shape[:-3]
    return np.ascontiguousarray(bones.reshape(-1, *bones.shape[-3:]), dtype=np.float64), lead


def _influences(bone_indices, bone_weights, vertices) -> tuple[NDArray, NDArray, NDArray]:
    """Contiguous int64 indices and float64 weights and vertices for the kernels."""
    return (
        np.ascontiguousarray(bone_indices, dtype=np.int64),
        np.ascontiguousarray(bone_weights, dtype=np.float64),
        np.ascontiguousarray(vertices, dtype=np.float64),
    )


def _run_kernel(kernel, bones, lead, idx, w, v, normals):
    """Call a skinning kernel on flattened frames and shape its outputs ``(..., V, 3)``."""
    has_n = normals is not None
    n = np.ascontiguousarray(normals, dtype=np.float64) if has_n else np.zeros((1, 3))
    out_v = np.empty((bones.shape[0], len(v), 3))
    out_n = np.empty((bones.shape[0], len(v), 3)) if has_n else np.empty((1, 1, 3))
    kernel(bones, idx, w, v, n, out_v, out_n, has_n)
    if not has_n:
        return out_v.reshape(*lead, len(v), 3)
    return out_v.reshape(*lead, len(v), 3), out_n.reshape(*lead, len(v), 3)


def linear_blend_skinning(
    bones: ArrayLike,
    bone_indices: ArrayLike,
    bone_weights: ArrayLike,
    vertices: ArrayLike,
    normals: ArrayLike | None = None,
    *,
    dtype: Any = np.float64,
) -> NDArray | tuple[NDArray, NDArray]:
    """Linear blend skinning.

    Args:
        bones: ``(..., B, 3, 4)`` (or ``(..., B, 4, 4)``) skinning matrices per frame.
        bone_indices, bone_weights: ``(V, K)`` influences (weights summing to 1).
        vertices: ``(V, 3)`` bind-space positions.
        normals: optional ``(V, 3)`` bind-space normals; returned skinned and normalised.
        dtype: ``np.float64`` (the compiled loop, all frames in one call), or ``np.float32``
            for the matrix-product path from 8 frames on (:func:`lbs_batch`; 1e-7 relative
            precision; faster than the loop only without normals and for few bones).
    Returns:
        ``(..., V, 3)`` positions, and normals when given.

    The compiled loop costs ``K`` blended bone matrices per vertex-frame; the matrix product
    costs all ``B`` bones (a dense ``(3F, 4B) @ (4B, V)``), so for real rigs (``B`` of 20 or
    more, ``K`` = 4) the loop is 2-4 times faster in float64, and does not compete with other
    processes for BLAS threads (29 frames x 17,336 vertices with normals, 2 shared cores: 63 ms
    as a float64 matrix product, 10 ms in the loop, DQS 18 ms).
    """
    b = np.asarray(bones, dtype=np.float64)[..., :3, :]
    flat, lead = _flat(b)
    idx, w, v = _influences(bone_indices, bone_weights, vertices)
    if np.dtype(dtype) != np.float64 and flat.shape[0] >= _BATCH_FRAMES:
        out = lbs_batch(flat, idx, w, v, normals, dtype=dtype)
        if normals is None:
            return out.reshape(*lead, len(v), 3)
        return out[0].reshape(*lead, len(v), 3), out[1].reshape(*lead, len(v), 3)
    return _run_kernel(_kernels.lbs, flat, lead, idx, w, v, normals)


def lbs_batch(
    bones: NDArray,
    bone_indices: NDArray,
    bone_weights: NDArray,
    vertices: NDArray,
    normals: NDArray | None = None,
    *,
    dtype: Any = np.float64,
) -> NDArray | tuple[NDArray, NDArray]:
    """LBS of ``F`` frames as one matrix product (see :func:`lbs_batch_planar`), returned as
    C-contiguous ``(F, V, 3)`` positions (and normals) in ``dtype``."""
    out = lbs_batch_planar(bones, bone_indices, bone_weights, vertices, normals, dtype=dtype)
    if normals is None:
        return np.ascontiguousarray(out.transpose(0, 2, 1))
    return tuple(np.ascontiguousarray(a.transpose(0, 2, 1)) for a in out)


def lbs_batch_planar(
    bones: NDArray,
    bone_indices: NDArray,
    bone_weights: NDArray,
    vertices: NDArray,
    normals: NDArray | None = None,
    *,
    dtype: Any = np.float64,
    out_positions: NDArray | None = None,
    out_normals: NDArray | None = None,
) -> NDArray | tuple[NDArray, NDArray]:
    """LBS of ``F`` frames as one matrix product, ``M (3F, 4B) @ A (4B, V)``.

    Column ``v`` of ``A`` holds ``w_vb * (x, y, z, 1)`` in bone ``b``'s four rows and row
    ``3f + i`` of ``M`` row ``i`` of every bone matrix of frame ``f``; normals likewise with
    ``w_vb * n_v`` and the linear parts, then normalised in place.

    Args:
        bones: ``(F, B, 3, 4)`` skinning matrices.
        bone_indices, bone_weights, vertices, normals: as :func:`linear_blend_skinning`.
        dtype: ``np.float64`` or ``np.float32`` (half the memory traffic, twice the BLAS
            speed, 1e-7 relative precision).
        out_positions, out_normals: optional caller-owned ``(F, 3, V)`` C-contiguous arrays of
            ``dtype`` to write into (reusing buffers avoids the cost of fresh memory, which is
            most of the time on small machines).
    Returns:
        planar ``(F, 3, V)`` positions (and normals): component ``i`` of vertex ``v`` in frame
        ``f`` is ``[f, i, v]``, the layout GPUs and vectorised code like.
    """
    dt = np.dtype(dtype)
    f, nb = bones.shape[:2]
    nv = len(vertices)
    idx, w, v = _influences(bone_indices, bone_weights, vertices)
    do_n = normals is not None
    n = np.ascontiguousarray(normals, dtype=np.float64) if do_n else np.zeros((1, 3))
    at = np.zeros((4 * nb, nv), dtype=dt)
    ant = np.zeros((3 * nb, nv), dtype=dt) if do_n else np.zeros((1, 1), dtype=dt)
    _kernels.skin_matrix_t(idx, w, v, n, at, ant, do_n)

    def target(buf, what):
        if buf is None:
            return np.empty((f, 3, nv), dtype=dt)
        if buf.shape != (f, 3, nv) or buf.dtype != dt or not buf.flags.c_contiguous:
            raise SkinningError(f"{what} must be a C-contiguous ({f}, 3, {nv}) {dt} array")
        return buf

    pos = target(out_positions, "out_positions")
    m = np.ascontiguousarray(np.transpose(bones, (0, 2, 1, 3)).reshape(f * 3, nb * 4), dtype=dt)
    np.matmul(m, at, out=pos.reshape(f * 3, nv))
    if not do_n:
        return pos
    nrm = target(out_normals, "out_normals")
    r = np.ascontiguousarray(
        np.transpose(bones[..., :3], (0, 2, 1, 3)).reshape(f * 3, nb * 3), dtype=dt
    )
    np.matmul(r, ant, out=nrm.reshape(f * 3, nv))
    length = np.sqrt(np.einsum("fiv,fiv->fv", nrm, nrm))  # vectorised in dtype
    nrm *= (1 / np.maximum(length, np.finfo(dt).tiny))[:, None, :]
    return pos, nrm


def dual_quaternions(bones: ArrayLike) -> NDArray[np.float64]:
    """``(..., B, 8)`` unit dual quaternions (real ``w, x, y, z``, dual ``w, x, y, z``) of the
    rigid part of affine bone matrices ``(..., B, 3, 4)`` (any scale is divided out)."""
    b = np.asarray(bones, dtype=np.float64)
    lin = b[..., :3, :3]
    n = np.linalg.norm(lin, axis=-2, keepdims=True)
    real = matrix_to_quat(lin / np.where(n > 0, n, 1.0))
    t = np.concatenate([np.zeros((*b.shape[:-2], 1)), b[..., :3, 3]], axis=-1)
    dual = 0.5 * quat_mul(t, real)
    return np.concatenate([real, dual], axis=-1)


def dual_quaternion_skinning(
    bones: ArrayLike,
    bone_indices: ArrayLike,
    bone_weights: ArrayLike,
    vertices: ArrayLike,
    normals: ArrayLike | None = None,
) -> NDArray | tuple[NDArray, NDArray]:
    """Dual-quaternion skinning (Kavan et al. 2007): blends rigid transforms without the
    volume loss and candy-wrapper twist of LBS. Arguments and results as
    :func:`linear_blend_skinning`; scale in the bone matrices is ignored."""
    dq = dual_quaternions(np.asarray(bones, dtype=np.float64)[..., :3, :])
    lead = dq.shape[:-2]
    flat = np.ascontiguousarray(dq.reshape(-1, *dq.shape[-2:]))
    idx, w, v = _influences(bone_indices, bone_weights, vertices)
    return _run_kernel(_kernels.dqs, flat, lead, idx, w, v, normals)


# ------------------------------------------------------------------------------ character


def _some(names: Sequence[str], n: int = 6) -> str:
    names = list(names)
    return ", ".join(names[:n]) + (f" and {len(names) - n} more" if len(names) > n else "")


def _name_keys(names: Sequence[str]) -> list[str]:
    """Comparison keys of joint names: the part after the last ``:`` or ``|`` (a namespace),
    lower case, letters and digits only, without a prefix that every name of the skeleton
    shares (3 characters or more)."""
    import re

    keys = [re.sub(r"[^0-9a-z]", "", re.split(r"[:|]", str(n))[-1].lower()) for n in names]
    if len(keys) >= 3:
        short = min(keys, key=len)
        size = next(
            (i for i in range(len(short)) if any(k[i] != short[i] for k in keys)), len(short)
        )
        common = short[:size]
        stripped = [k[len(common) :] for k in keys]
        if len(common) >= 3 and all(stripped) and len(set(stripped)) == len(set(keys)):
            keys = stripped
    return keys


def match_joint_names(source: Sequence[str], target: Sequence[str]) -> NDArray[np.int64]:
    """``(len(target),)`` index of the source joint each target joint follows, ``-1`` for
    none: the same name, else the same :func:`_name_keys` key (case, namespace prefixes such
    as ``mixamorig:``, separators and a prefix shared by all of a skeleton's names ignored).
    A key that two joints of one skeleton share is not used. Each source joint is used once.
    """
    exact = {n: i for i, n in enumerate(source)}
    out = np.full(len(target), -1, dtype=np.int64)
    used: set[int] = set()
    for j, n in enumerate(target):
        if n in exact:
            out[j] = exact[n]
            used.add(exact[n])
    sk = _name_keys(source)
    tk = _name_keys(target)
    by_key: dict[str, int] = {}
    dup: set[str] = set()
    for i, k in enumerate(sk):
        if k in by_key:
            dup.add(k)
        by_key[k] = i
    tdup = {k for k in tk if tk.count(k) > 1}
    for j, k in enumerate(tk):
        if out[j] >= 0 or k in dup or k in tdup or k not in by_key:
            continue
        i = by_key[k]
        if i not in used:
            out[j] = i
            used.add(i)
    return out


class Character:
    """A skinned character: a skeleton, meshes bound to it, its rest posture and motions.

    Args:
        skeleton: the skeleton.
        meshes: skinned meshes (rigid parts are one-bone skins, :meth:`SkinnedMesh.rigid`).
        rest: the bind/rest posture (default: the skeleton's rest pose).
        motions: motions of this skeleton (:class:`Motion` or :class:`KeyframeMotion`), each
            with a ``.name``.
        name: a label.
    """

    __slots__ = ("_meshes", "_motions", "_name", "_rest", "_skeleton")

    def __init__(
        self,
        skeleton: Skeleton,
        meshes: Sequence[SkinnedMesh],
        *,
        rest: Posture | None = None,
        motions: Sequence[Motion | KeyframeMotion] = (),
        name: str = "",
    ) -> None:
        self._skeleton = skeleton
        for m in meshes:
            if m.joints.max() >= len(skeleton):
                raise SkinningError(
                    f"mesh {m.name!r} is bound to joints the skeleton does not have"
                )
        self._meshes = tuple(meshes)
        self._rest = Posture.rest(skeleton) if rest is None else rest
        for mo in motions:
            if not mo.skeleton.same_topology(skeleton):
                raise MotionError(f"motion {mo.name!r} belongs to another skeleton")
        self._motions = tuple(motions)
        self._name = str(name)

    @property
    def skeleton(self) -> Skeleton:
        return self._skeleton

    @property
    def meshes(self) -> tuple[SkinnedMesh, ...]:
        return self._meshes

    @property
    def rest_posture(self) -> Posture:
        return self._rest

    @property
    def motions(self) -> tuple[Motion | KeyframeMotion, ...]:
        return self._motions

    @property
    def name(self) -> str:
        return self._name

    def motion(self, name: str | int) -> Motion | KeyframeMotion:
        """A motion by name or index."""
        if isinstance(name, int):
            return self._motions[name]
        for m in self._motions:
            if m.name == name:
                return m
        raise MotionError(f"no motion named {name!r}; have {[m.name for m in self._motions]}")

    def with_motions(self, motions: Sequence[Motion | KeyframeMotion]) -> Character:
        return Character(
            self._skeleton, self._meshes, rest=self._rest, motions=motions, name=self._name
        )

    def __repr__(self) -> str:
        nv = sum(m.mesh.num_vertices for m in self._meshes)
        return (
            f"<Character {self._name!r}: {len(self._skeleton)} joints, {len(self._meshes)} meshes, "
            f"{nv} vertices, {len(self._motions)} motions>"
        )

    def bone_matrices(self, pose: Posture | Motion | None = None) -> list[NDArray]:
        """Per mesh ``(..., B, 3, 4)`` skinning matrices for ``pose`` (default: rest)."""
        world = _world_affine(self._skeleton, self._rest if pose is None else pose)
        return [bone_matrices(world, m) for m in self._meshes]

    def skin(
        self,
        pose: Posture | Motion | None = None,
        method: Method = "lbs",
        *,
        normals: bool = False,
        dtype: Any = np.float64,
    ) -> list[NDArray] | list[tuple[NDArray, NDArray]]:
        """World positions of every mesh's vertices.

        Args:
            pose: a :class:`Posture` (result ``(V, 3)`` per mesh), a :class:`Motion` (``(F, V,
                3)``) or ``None`` for the rest posture.
            method: ``"lbs"`` or ``"dqs"``.
            normals: also return skinned normals (computed from the faces where a mesh has
                none): each item is then ``(positions, normals)``.
            dtype: see :func:`linear_blend_skinning`.
        """
        if method not in ("lbs", "dqs"):
            raise SkinningError(f"method must be 'lbs' or 'dqs', got {method!r}")
        if pose is not None and not pose.skeleton.same_topology(self._skeleton):
            raise MotionError("skin(): the pose belongs to another skeleton; use bind() first")
        out = []
        for m, bones in zip(self._meshes, self.bone_matrices(pose), strict=True):
            mesh = m.mesh.with_normals() if normals else m.mesh
            nrm = mesh.normals if normals else None
            if method == "lbs":
                out.append(
                    linear_blend_skinning(
                        bones, m.bone_indices, m.bone_weights, mesh.vertices, nrm, dtype=dtype
                    )
                )
            else:
                out.append(
                    dual_quaternion_skinning(
                        bones, m.bone_indices, m.bone_weights, mesh.vertices, nrm
                    )
                )
        return out

    def bind(
        self,
        motion: Motion,
        mapping: Mapping[str, str] | None = None,
        *,
        source_rest: Posture | None = None,
    ) -> Motion:
        """Play ``motion`` (of another skeleton with matching joint names) on this character.

        Joints are matched by name (``mapping`` renames the motion's joints first): exactly,
        else ignoring case, namespace prefixes (``mixamorig:Hips``, ``Armature|Hips``),
        separators (``left_hand`` = ``LeftHand``) and a prefix all of a skeleton's names share
        (``Bip01 ``, ``mixamorig_``). Each matched joint takes the motion's world-space
        rotation *relative to the motion skeleton's rest pose*, applied to this character's
        rest pose, so the two skeletons may have different local axes as long as their rest
        poses agree (both T-poses, say). The first matched joint (the hips) follows the
        motion's root path, scaled by the ratio of the matched bones' lengths. Unmatched joints
        keep the rest posture, with an :class:`AnimkitWarning` naming them.

        Raises:
            MotionError: no joint name matches (the motion would play as a frozen rest pose).
        """
        src = motion.skeleton
        dst = self._skeleton
        src_names = [(mapping or {}).get(n, n) for n in src.names]
        match = match_joint_names(src_names, dst.names)
        matched = np.nonzero(match >= 0)[0]
        if matched.size == 0:
            raise MotionError(
                "bind(): no joint of the character matches a joint of the motion by name "
                f"(character: {_some(dst.names)}; motion: {_some(src_names)}); "
                "pass mapping={motion joint: character joint} (animkit render: --map A=B,...)"
            )
        unmatched = [dst.names[j] for j in np.nonzero(match < 0)[0]]
        if unmatched:
            warnings.warn(
                f"bind(): {len(unmatched)} of {len(dst)} joints of the character have no "
                f"joint of the same name in motion {motion.name!r} and keep their rest pose: "
                f"{_some(unmatched, 12)}",
                AnimkitWarning,
                stacklevel=2,
            )
        f = motion.num_frames
        src_world = kinematics.forward_kinematics(motion).quaternions  # (F, Js, 4)
        src_ref = Posture.rest(src) if source_rest is None else source_rest
        src_rest = kinematics.forward_kinematics(src_ref).quaternions  # (Js, 4)
        rest_frames = kinematics.forward_kinematics(self._rest)
        dst_rest = rest_frames.quaternions  # (J, 4) rotation part of the rest world frames
        world = np.broadcast_to(dst_rest, (f, len(dst), 4)).copy()
        rest_local = self._rest.rotations
        ident = np.array([1.0, 0.0, 0.0, 0.0])
        for j in range(len(dst)):  # world orientations, parents first
            p = dst.parents[j]
            if match[j] >= 0:
                s = match[j]
                delta = quat_mul(src_world[:, s], quat_conjugate(src_rest[s]))
                world[:, j] = quat_mul(delta, dst_rest[j])
            else:  # unmatched: the rest local rotation under the (moving) parent
                world[:, j] = quat_mul(world[:, p] if p >= 0 else ident, rest_local[j])
        local = kinematics.local_rotations(dst, world)  # inverse FK

        # Root path: the hips go where the source's hips go (both worlds stand on y = 0),
        # scaled by the ratio of the hip heights above the feet in the two rest poses.
        hips = int(matched[0])
        s_hips = int(match[hips])
        src_rest_pos = src_ref.joint_positions()[match[matched]]
        dst_rest_pos = rest_frames.positions[matched]
        h_src = src_rest_pos[0, 1] - src_rest_pos[:, 1].min()
        h_dst = dst_rest_pos[0, 1] - dst_rest_pos[:, 1].min()
        if h_src > 1e-9 and h_dst > 1e-9:
            ratio = h_dst / h_src
        else:
            kids = matched[1:]
            len_dst = np.linalg.norm(dst.offsets[kids], axis=1).sum()
            len_src = np.linalg.norm(src.offsets[match[kids]], axis=1).sum()
            ratio = len_dst / len_src if len_src > 1e-12 and len_dst > 1e-12 else 1.0
        target = ratio * motion.joint_positions()[:, s_hips]
        root = np.broadcast_to(self._rest.root_position, (f, 3)).copy()
        tr = None
        if self._rest.translations is not None:
            tr = np.broadcast_to(self._rest.translations, (f, len(dst), 3)).copy()
        if hips == 0:
            root = target
        else:  # the joints above the hips hold their rest pose: solve the hips' translation
            p = dst.parents[hips]
            if tr is None:
                tr = np.broadcast_to(self._rest.local_translations(), (f, len(dst), 3)).copy()
            offset = target - rest_frames.positions[p]
            tr[:, hips] = np.linalg.solve(rest_frames.rotations[p], offset.T).T
        sc = (
            None
            if self._rest.scales is None
            else np.broadcast_to(self._rest.scales, (f, len(dst), 3))
        )
        return Motion(
            dst, local, root, motion.frame_time, translations=tr, scales=sc, name=motion.name
        )
