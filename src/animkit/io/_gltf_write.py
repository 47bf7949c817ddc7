"""Building glTF 2.0 documents (with pygltflib) from characters and motions.

Node ``j`` is skeleton joint ``j`` with the rest posture as its TRS; each mesh gets a node at
the scene root with a skin over the joints it uses (glTF ignores a skinned mesh node's own
transform). Rigid parts are written as one-joint skins. Animations: one per motion, a sampler
per animated joint and path; keyframe tracks keep their key times and interpolation (LINEAR,
STEP, CUBICSPLINE), sampled motions become LINEAR tracks at the frame times.
"""

from __future__ import annotations

import base64

import numpy as np
import pygltflib as g
from numpy.typing import NDArray

from ..errors import AnimkitError
from ..motion import KeyframeMotion, Motion, Posture, Track
from ..skinning import Character, inverse_bind_matrices

_FLOAT = 5126
_ARRAY = 34962
_ELEMENT = 34963


class _Builder:
    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list[g.BufferView] = []
        self.accessors: list[g.Accessor] = []

    def add(
        self,
        arr: NDArray,
        kind: str,
        *,
        ctype: int = _FLOAT,
        target: int | None = None,
        minmax: bool = False,
        normalized: bool = False,
    ) -> int:
        dt = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[ctype]
        a = np.ascontiguousarray(arr, dtype=dt)
        pad = (-len(self.blob)) % 4
        self.blob += b"\x00" * pad
        off = len(self.blob)
        self.blob += a.tobytes()
        self.views.append(
            g.BufferView(buffer=0, byteOffset=off, byteLength=a.nbytes, target=target)
        )
        count = a.shape[0]
        acc = g.Accessor(
            bufferView=len(self.views) - 1,
            componentType=ctype,
            count=count,
            type=kind,
            normalized=normalized or None,
        )
        if minmax:
            flat = a.reshape(count, -1)
            acc.min = [float(x) for x in flat.min(axis=0)]
            acc.max = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def add_bytes(self, data: bytes) -> int:
        """A buffer view holding ``data`` (an image): its index."""
        self.blob += b"\x00" * ((-len(self.blob)) % 4)
        self.views.append(g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data)))
        self.blob += data
        return len(self.views) - 1


def _png(texture: NDArray) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(texture, dtype=np.uint8), "RGBA").save(buf, "PNG")
    return buf.getvalue()


def _xyzw(q: NDArray) -> NDArray:
    return np.roll(np.asarray(q, dtype=np.float64), -1, axis=-1)


def _track_sampler(b: _Builder, track: Track, path: str) -> g.AnimationSampler:
    track = track.as_cubic()  # hermite/squad curves: CUBICSPLINE with their key tangents
    times = b.add(track.times[:, None], "SCALAR", minmax=True)
    vals = track.values
    kind = "VEC4" if path == "rotation" else "VEC3"
    conv = _xyzw if path == "rotation" else np.asarray
    if track.interpolation == "cubic":
        out = np.stack(
            [conv(track.in_tangents), conv(vals), conv(track.out_tangents)], axis=1
        ).reshape(-1, vals.shape[1])
        interp = "CUBICSPLINE"
    else:
        out = conv(vals)
        interp = "STEP" if track.interpolation == "step" else "LINEAR"
    return g.AnimationSampler(input=times, output=b.add(out, kind), interpolation=interp)


def _keyframe_tracks(km: KeyframeMotion, rest: Posture) -> list[tuple[int, str, Track]]:
    """(joint, path, track) for every track that changes or differs from the rest pose."""
    out = []
    rest_local = rest.local_translations()
    rest_scale = np.ones((len(km.skeleton), 3)) if rest.scales is None else rest.scales

    def needed(track: Track, rest_value: NDArray, quat: bool) -> bool:
        if track.times.size > 1:
            return True
        v = track.values[0]
        if quat:
            return abs(abs(float(np.dot(v, rest_value))) - 1.0) > 1e-12
        return not np.allclose(v, rest_value, atol=1e-12, rtol=0)

    for j, tr in enumerate(km.rotation_tracks):
        if needed(tr, rest.rotations[j], True):
            out.append((j, "rotation", tr))
    if needed(km.root_track, rest_local[0], False):
        out.append((0, "translation", km.root_track))
    for j, tr in enumerate(km.translation_tracks or ()):
        if j > 0 and needed(tr, rest_local[j], False):
            out.append((j, "translation", tr))
    for j, tr in enumerate(km.scale_tracks or ()):
        if needed(tr, rest_scale[j], False):
            out.append((j, "scale", tr))
    return out


def _motion_tracks(m: Motion, rest: Posture) -> list[tuple[int, str, Track]]:
    t = m.times
    out = []
    sk = m.skeleton
    for j in range(len(sk)):
        out.append((j, "rotation", Track(t, m.rotations[:, j])))
    out.append((0, "translation", Track(t, m.root_positions)))
    if m.translations is not None:
        for j in range(1, len(sk)):
            if np.any(np.abs(m.translations[:, j] - sk.offsets[j]) > 1e-12):
                out.append((j, "translation", Track(t, m.translations[:, j])))
    if m.scales is not None:
        for j in range(len(sk)):
            if np.any(np.abs(m.scales[:, j] - 1.0) > 1e-12):
                out.append((j, "scale", Track(t, m.scales[:, j])))
    return out


def build_gltf(
    obj: Character | Motion | KeyframeMotion, *, binary: bool, fps: float | None = None
) -> bytes:
    """glTF (``binary=False``: JSON with a data-URI buffer) or GLB bytes."""
    if isinstance(obj, (Motion, KeyframeMotion)):
        rest = Posture.rest(obj.skeleton)
        char = Character(
            obj.skeleton, [], rest=rest, motions=[obj], name=obj.name or obj.skeleton.name
        )
        bare = True
    elif isinstance(obj, Character):
        char = obj
        bare = False
    else:
        raise AnimkitError(f"cannot write a {type(obj).__name__} as glTF")
    sk = char.skeleton
    rest = char.rest_posture
    b = _Builder()
    nodes: list[g.Node] = []
    local_t = rest.local_translations()
    for j in range(len(sk)):
        node = g.Node(name=sk.names[j], translation=[float(x) for x in local_t[j]])
        q = _xyzw(rest.rotations[j])
        if not np.allclose(q, [0, 0, 0, 1]):
            node.rotation = [float(x) for x in q]
        if rest.scales is not None and not np.allclose(rest.scales[j], 1.0):
            node.scale = [float(x) for x in rest.scales[j]]
        node.children = [int(c) for c in sk.children(j)]
        nodes.append(node)
    scene_nodes = [int(r) for r in sk.roots]
    meshes: list[g.Mesh] = []
    skins: list[g.Skin] = []
    materials = [
        g.Material(
            name="animkit_default",
            pbrMetallicRoughness=g.PbrMetallicRoughness(
                baseColorFactor=[0.8, 0.62, 0.5, 1.0], metallicFactor=0.0, roughnessFactor=0.7
            ),
            doubleSided=False,
        )
    ]
    images: list[g.Image] = []
    textures: list[g.Texture] = []
    material_index: dict[int, int] = {}

    def material_of(mat) -> int:
        """Index of ``mat`` (a Material or None) in ``materials``, added on first use."""
        if mat is None:
            return 0
        if id(mat) not in material_index:
            pbr = g.PbrMetallicRoughness(
                baseColorFactor=[float(x) for x in mat.base_color],
                metallicFactor=0.0,
                roughnessFactor=0.7,
            )
            if mat.texture is not None:
                images.append(
                    g.Image(bufferView=b.add_bytes(_png(mat.texture)), mimeType="image/png")
                )
                textures.append(g.Texture(source=len(images) - 1))
                pbr.baseColorTexture = g.TextureInfo(index=len(textures) - 1)
            materials.append(g.Material(name=mat.name or None, pbrMetallicRoughness=pbr))
            material_index[id(mat)] = len(materials) - 1
        return material_index[id(mat)]

    for sm in char.meshes:
        mesh = sm.mesh
        attrs = g.Attributes(POSITION=b.add(mesh.vertices, "VEC3", target=_ARRAY, minmax=True))
        if mesh.normals is not None:
            attrs.NORMAL = b.add(mesh.normals, "VEC3", target=_ARRAY)
        if mesh.uvs is not None:
            attrs.TEXCOORD_0 = b.add(mesh.uvs, "VEC2", target=_ARRAY)
        k = sm.bone_indices.shape[1]
        sets = -(-k // 4)
        idx = np.zeros((mesh.num_vertices, 4 * sets), dtype=np.int64)
        w = np.zeros((mesh.num_vertices, 4 * sets))
        idx[:, :k] = sm.bone_indices
        w[:, :k] = sm.bone_weights
        idx[w == 0] = 0  # the spec wants unused influences to name joint 0
        jtype = 5121 if len(sm.joints) <= 256 else 5123
        if len(sm.joints) > 65536:
            raise AnimkitError("glTF joints are 16-bit: a skin can have at most 65536 joints")
        for s in range(sets):
            setattr(
                attrs,
                f"JOINTS_{s}",
                b.add(idx[:, 4 * s : 4 * s + 4], "VEC4", ctype=jtype, target=_ARRAY),
            )
            setattr(attrs, f"WEIGHTS_{s}", b.add(w[:, 4 * s : 4 * s + 4], "VEC4", target=_ARRAY))
        faces = mesh.faces.reshape(-1)
        ind = b.add(
            faces[:, None],
            "SCALAR",
            ctype=5125 if mesh.num_vertices > 65535 else 5123,
            target=_ELEMENT,
        )
        meshes.append(
            g.Mesh(
                name=mesh.name,
                primitives=[
                    g.Primitive(attributes=attrs, indices=ind, material=material_of(mesh.material))
                ],
            )
        )
        ibm = np.transpose(sm.inverse_bind, (0, 2, 1)).reshape(-1, 16)  # column-major
        skins.append(
            g.Skin(joints=[int(x) for x in sm.joints], inverseBindMatrices=b.add(ibm, "MAT4"))
        )
        nodes.append(g.Node(name=mesh.name, mesh=len(meshes) - 1, skin=len(skins) - 1))
        scene_nodes.append(len(nodes) - 1)
    if bare:
        # a skin over the whole skeleton so importers build an armature
        ibm = np.transpose(inverse_bind_matrices(rest), (0, 2, 1)).reshape(-1, 16)
        skins.append(
            g.Skin(
                name=sk.name or "skeleton",
                joints=list(range(len(sk))),
                inverseBindMatrices=b.add(ibm, "MAT4"),
                skeleton=int(sk.roots[0]),
            )
        )
    animations = []
    for mi, mo in enumerate(char.motions):
        if isinstance(mo, KeyframeMotion):
            tracks = _keyframe_tracks(mo, rest)
        else:
            tracks = _motion_tracks(mo if fps is None else mo.resample(fps), rest)
        samplers = []
        channels = []
        for j, path, tr in tracks:
            samplers.append(_track_sampler(b, tr, path))
            channels.append(
                g.AnimationChannel(
                    sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=j, path=path)
                )
            )
        if channels:
            animations.append(
                g.Animation(name=mo.name or f"animation_{mi}", samplers=samplers, channels=channels)
            )
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="animkit"),
        scene=0,
        scenes=[g.Scene(name=char.name or "scene", nodes=scene_nodes)],
        nodes=nodes,
        meshes=meshes,
        skins=skins,
        materials=materials if meshes else [],
        images=images,
        textures=textures,
        animations=animations,
        accessors=b.accessors,
        bufferViews=b.views,
    )
    blob = bytes(b.blob)
    if binary:
        gltf.buffers = [g.Buffer(byteLength=len(blob))]
        gltf.set_binary_blob(blob)
        return b"".join(gltf.save_to_bytes())
    gltf.buffers = [
        g.Buffer(
            byteLength=len(blob),
            uri="data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
        )
    ]
    return gltf.to_json().encode("utf-8")
