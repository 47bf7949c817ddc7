"""glTF 2.0: skinning against three.js, round trips, BVH <-> glTF, the file features."""

from __future__ import annotations

import base64
import json
import struct
import warnings

import numpy as np
import pytest

import animkit
from animkit import AnimkitWarning, ParseError
from animkit.io.gltf import read_gltf
from animkit.skinning import Character

MODELS = {
    "RiggedSimple": "gltf/khronos_via_delfem2/RiggedSimple.glb",
    "RiggedFigure": "gltf/khronos_via_delfem2/RiggedFigure.glb",
    "CesiumMan": "gltf/khronos_via_delfem2/CesiumMan.glb",
    "Fox": "gltf/khronos_via_bevy/Fox.glb",
    "SimpleSkin": "gltf/khronos_via_bevy/SimpleSkin.gltf",
}


def load_quiet(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnimkitWarning)
        return animkit.load(path)


@pytest.mark.parametrize("name", list(MODELS))
def test_skinned_vertices_match_threejs(shared_data, name):
    char = load_quiet(shared_data / MODELS[name])
    ref = json.loads(
        (shared_data / f"reference/gltf_skinning_threejs/{name}_skinned_ref.json").read_text()
    )
    clip = char.motions[ref["clip_index"]]
    for sample in ref["samples"]:
        pose = clip.posture_at(sample["time_s"])
        ours = char.skin(pose)
        for k, mesh_ref in enumerate(sample["meshes"]):
            theirs = np.asarray(mesh_ref["skinned_world_positions_xyz"]).reshape(-1, 3)
            size = np.ptp(theirs, axis=0).max()
            assert ours[k].shape == theirs.shape
            assert np.abs(ours[k] - theirs).max() <= 1e-4 * size, (name, sample["time_s"])
        # joint world matrices too (SimpleSkin's are three.js's unnormalised ones: see its notes)
        if name != "SimpleSkin":
            frames = pose.forward_kinematics().matrices[char.meshes[0].joints]
            theirs_m = (
                np.asarray(sample["joint_world_matrices_colmajor"])
                .reshape(-1, 4, 4)
                .transpose(0, 2, 1)
            )
            assert np.abs(frames - theirs_m).max() <= 1e-4 * size


def test_character_api(shared_data):
    with pytest.warns(AnimkitWarning, match="renormalised"):
        char = animkit.load(shared_data / MODELS["CesiumMan"])
    assert isinstance(char, Character)
    assert len(char.meshes) == 1 and char.meshes[0].mesh.num_vertices == 3273
    assert char.meshes[0].mesh.normals is not None and char.meshes[0].mesh.uvs is not None
    w = char.meshes[0].bone_weights
    assert np.allclose(w.sum(axis=1), 1.0)
    fox = load_quiet(shared_data / MODELS["Fox"])
    assert [m.name for m in fox.motions] == ["Survey", "Walk", "Run"]
    # vertices in POSITION accessor order; rest skinning reproduces the bind shape
    rest = fox.skin()[0]
    assert rest.shape == (1728, 3)
    # skinning a whole motion at once equals posture by posture
    m = fox.motion("Walk").to_motion(30)
    batch = fox.skin(m)[0]
    assert batch.shape == (len(m), 1728, 3)
    assert np.allclose(batch[5], fox.skin(m.posture(5))[0], atol=1e-9)
    _, nrm = fox.skin(m.posture(3), normals=True)[0]
    assert np.allclose(np.linalg.norm(nrm, axis=-1), 1.0)


def test_dqs_matches_blender_preserve_volume(shared_data):
    """DQS against Blender's armature modifier with Preserve Volume (CesiumMan, 3 times): to
    1e-4 of the model's size, where Blender's own LBS of the same frames differs by 1e-2 (so
    LBS would fail this test)."""
    ref = json.loads(
        (shared_data / "reference/gltf_skinning_blender_dqs/CesiumMan_dqs.json").read_text()
    )
    char = load_quiet(shared_data / MODELS["CesiumMan"])
    clip = char.motions[ref["clip_index"]]
    for k, t in enumerate(ref["times"]):
        theirs = np.asarray(ref["meshes"][0]["positions"][k]).reshape(-1, 3)
        size = np.ptp(theirs, axis=0).max()
        ours = char.skin(clip.posture_at(t), method="dqs")[0]
        assert np.abs(ours - theirs).max() < 1e-4 * size, t
        lbs = char.skin(clip.posture_at(t))[0]
        assert np.abs(lbs - theirs).max() > 5e-3 * size  # the reference tells the two apart


@pytest.mark.parametrize("name", [*list(MODELS), "rig_transfer"])
@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_write_read_round_trip(shared_data, tmp_path, name, ext):
    rel = MODELS.get(name, "gltf/delfem2/rig_transfer_from_bvh.glb")
    a = load_quiet(shared_data / rel)
    out = tmp_path / f"out{ext}"
    animkit.save(a, out)
    b = load_quiet(out)
    assert b.skeleton.names == a.skeleton.names
    assert [m.name for m in b.motions] == [m.name for m in a.motions]
    size = max(np.ptp(m.mesh.vertices, axis=0).max() for m in a.meshes)
    for va, vb in zip(a.skin(), b.skin(), strict=True):
        assert np.abs(va - vb).max() <= 1e-5 * size
    for ma, mb in zip(a.motions, b.motions, strict=True):
        for t in np.linspace(ma.start_time, ma.end_time, 4):
            pa, pb = ma.posture_at(t), mb.posture_at(t)
            assert np.abs(pa.joint_positions() - pb.joint_positions()).max() <= 1e-5 * size
            for va, vb in zip(a.skin(pa), b.skin(pb), strict=True):
                assert np.abs(va - vb).max() <= 1e-5 * size


def test_bvh_to_gltf_and_back(shared_data, tmp_path):
    m = animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    animkit.save(m, tmp_path / "a.glb")
    char = animkit.load(tmp_path / "a.glb")
    assert char.skeleton.names == m.skeleton.names and not char.meshes
    km = char.motions[0]
    rot, root, tr, sc = km.sample_arrays(km.key_times)
    pos = animkit.kinematics.joint_positions_arrays(char.skeleton, rot, root, tr, sc)
    height = 27.0
    assert np.abs(pos - m.joint_positions()).max() <= 1e-5 * height  # float32 storage
    animkit.save(char, tmp_path / "b.bvh")
    back = animkit.load(tmp_path / "b.bvh")
    assert back.num_frames == m.num_frames
    assert back.frame_time == pytest.approx(m.frame_time, rel=1e-6)
    assert np.abs(back.joint_positions() - m.joint_positions()).max() <= 1e-4 * height


def test_bvh_played_on_skinned_mesh(shared_data):
    """delfem2's mesh carries the CMU joint names: a CMU BVH binds to it by name."""
    char = load_quiet(shared_data / "gltf/delfem2/rig_transfer_from_bvh.glb")
    walk = animkit.load(shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh")
    with pytest.warns(AnimkitWarning, match=r"1 of 32 joints .* rest pose: walk$"):
        bound = char.bind(walk)  # the rig's scene root node 'walk' is no BVH joint
    assert bound.skeleton is char.skeleton and bound.num_frames == walk.num_frames
    verts = char.skin(bound[::40])[0]
    assert np.all(np.isfinite(verts))
    # the mesh follows the root: its centre moves with the BVH's hips
    hips = walk.joint_positions()[::40, 0]
    centre = verts.mean(axis=1)
    move_mesh = centre[-1] - centre[0]
    move_hips = hips[-1] - hips[0]
    assert np.linalg.norm(move_mesh - move_hips) < 0.1 * np.linalg.norm(move_hips) + 1.0
    # hands: the vertices nearest the hand joint at rest stay near it when posed
    sk = char.skeleton
    hand = sk.index("LeftHand")
    rest_pos = char.rest_posture.joint_positions()[hand]
    near = np.argsort(np.linalg.norm(char.skin()[0] - rest_pos, axis=1))[:20]
    posed_hand = bound[::40].joint_positions()[:, hand]
    assert np.all(np.linalg.norm(verts[:, near].mean(axis=1) - posed_hand, axis=1) < 2.0)


# ------------------------------------------------------------------------- file features


def _mini_gltf(**over):
    """A two-joint skinned triangle strip, buffers as a data URI."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    joints = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]], np.uint8)
    weights = np.array([[1, 0, 0, 0]] * 4, np.float32)
    ibm = np.stack([np.eye(4), np.eye(4)]).astype(np.float32)
    ibm[1, 3, 1] = -1.0  # column-major: translation (0, -1, 0) of joint 1
    times = np.array([0.0, 1.0], np.float32)
    rot = np.array([[0, 0, 0, 1], [0, 0, np.sin(0.25 * np.pi), np.cos(0.25 * np.pi)]], np.float32)
    blobs = [
        pos.tobytes(),
        joints.tobytes(),
        weights.tobytes(),
        ibm.tobytes(),
        times.tobytes(),
        rot.tobytes(),
        np.array([0, 1, 2, 2, 1, 3], np.uint16).tobytes(),
    ]
    offs = np.cumsum([0] + [len(b) for b in blobs])
    buf = b"".join(blobs)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 2]}],
        "nodes": [
            {"name": "root", "children": [1]},
            {"name": "tip", "translation": [0, 1, 0]},
            {"name": "skin", "mesh": 0, "skin": 0},
        ],
        "meshes": [
            {
                "primitives": [
                    {"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}, "indices": 6}
                ]
            }
        ],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": 3}],
        "animations": [
            {
                "samplers": [{"input": 4, "output": 5, "interpolation": "LINEAR"}],
                "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}],
            }
        ],
        "buffers": [
            {
                "byteLength": len(buf),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": int(offs[i]), "byteLength": len(blobs[i])} for i in range(7)
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 4,
                "type": "VEC3",
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            },
            {"bufferView": 1, "componentType": 5121, "count": 4, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "MAT4"},
            {
                "bufferView": 4,
                "componentType": 5126,
                "count": 2,
                "type": "SCALAR",
                "min": [0],
                "max": [1],
            },
            {"bufferView": 5, "componentType": 5126, "count": 2, "type": "VEC4"},
            {"bufferView": 6, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    for k, v in over.items():
        doc[k] = v
    return doc


def _write(tmp_path, doc, name="m.gltf"):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_minimal_file_semantics(tmp_path):
    char = read_gltf(_write(tmp_path, _mini_gltf()))
    assert char.skeleton.names == ("root", "tip")
    clip = char.motions[0]
    rest = char.skin(clip.posture_at(0.0))[0]
    assert np.allclose(rest, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], atol=1e-6)
    turned = char.skin(clip.posture_at(1.0))[0]  # tip joint turned 90 deg about Z at (0, 1, 0)
    assert np.allclose(turned[2:], [[0, 1, 0], [0, 2, 0]], atol=1e-6)
    half = char.skin(clip.posture_at(0.5))[0]
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    assert np.allclose(half[3], [c, 1 + s, 0], atol=1e-6)


def test_step_and_cubicspline(tmp_path):
    doc = _mini_gltf()
    doc["animations"][0]["samplers"][0]["interpolation"] = "STEP"
    step = read_gltf(_write(tmp_path, doc)).motions[0]
    assert np.allclose(step.posture_at(0.9).rotations[1], [1, 0, 0, 0])
    # CUBICSPLINE: in-tangent, value, out-tangent per key; zero tangents = smoothstep
    rot = np.array(
        [
            [0, 0, 0, 0],
            [0, 0, 0, 1],
            [0, 0, 0, 0],
            [0, 0, 0, 0],
            [0, 0, np.sin(0.25 * np.pi), np.cos(0.25 * np.pi)],
            [0, 0, 0, 0],
        ],
        np.float32,
    )
    doc = _mini_gltf()
    buf = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]) + rot.tobytes()
    doc["buffers"][0] = {
        "byteLength": len(buf),
        "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode(),
    }
    doc["bufferViews"].append(
        {"buffer": 0, "byteOffset": len(buf) - rot.nbytes, "byteLength": rot.nbytes}
    )
    doc["accessors"].append({"bufferView": 7, "componentType": 5126, "count": 6, "type": "VEC4"})
    doc["animations"][0]["samplers"][0] = {"input": 4, "output": 7, "interpolation": "CUBICSPLINE"}
    cubic = read_gltf(_write(tmp_path, doc)).motions[0]
    q = cubic.posture_at(0.5).rotations[1]
    # smoothstep(0.5) = 0.5 of the way in component space, then normalised
    mid = np.array([1 + np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]) / 2
    assert np.allclose(q, mid / np.linalg.norm(mid), atol=1e-6)
    q25 = cubic.posture_at(0.25).rotations[1]
    s = 3 * 0.25**2 - 2 * 0.25**3
    v = np.array([1 - s + s * np.cos(np.pi / 4), 0, 0, s * np.sin(np.pi / 4)])
    assert np.allclose(q25, v / np.linalg.norm(v), atol=1e-6)


def test_sparse_normalized_and_many_influences(tmp_path):
    doc = _mini_gltf()
    buf = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))
    start = len(buf)
    # sparse: move vertex 3 to (2, 2, 0) on top of the POSITION accessor
    buf += (
        np.array([3], np.uint16).tobytes() + b"\x00\x00" + np.array([2, 2, 0], np.float32).tobytes()
    )
    # normalized ubyte weights in a second set (nonzero: 51/255 = 0.2 on joint 1 of every
    # vertex, 0 elsewhere) and a JOINTS_1 naming joint 1
    w8 = np.zeros((4, 4), np.uint8)
    w8[:, 0] = 51
    j8 = np.zeros((4, 4), np.uint8)
    j8[:, 0] = 1
    buf += w8.tobytes() + j8.tobytes()
    doc["buffers"][0] = {
        "byteLength": len(buf),
        "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode(),
    }
    n = len(doc["bufferViews"])
    doc["bufferViews"] += [
        {"buffer": 0, "byteOffset": start, "byteLength": 2},
        {"buffer": 0, "byteOffset": start + 4, "byteLength": 12},
        {"buffer": 0, "byteOffset": start + 16, "byteLength": 16},
        {"buffer": 0, "byteOffset": start + 32, "byteLength": 16},
    ]
    doc["accessors"][0]["sparse"] = {
        "count": 1,
        "indices": {"bufferView": n, "componentType": 5123},
        "values": {"bufferView": n + 1},
    }
    na = len(doc["accessors"])
    doc["accessors"] += [
        {
            "bufferView": n + 2,
            "componentType": 5121,
            "normalized": True,
            "count": 4,
            "type": "VEC4",
        },
        {"bufferView": n + 3, "componentType": 5121, "count": 4, "type": "VEC4"},
    ]
    doc["meshes"][0]["primitives"][0]["attributes"].update({"WEIGHTS_1": na, "JOINTS_1": na + 1})
    with pytest.warns(AnimkitWarning, match="renormalised"):  # 1.0 + 0.2 per vertex
        char = read_gltf(_write(tmp_path, doc))
    sm = char.meshes[0]
    assert sm.bone_indices.shape == (4, 8)  # both sets kept
    assert np.allclose(sm.mesh.vertices[3], [2, 2, 0])
    # decoded: set 0 gives weight 1 to joint 0 (vertices 0, 1) or joint 1 (vertices 2, 3),
    # set 1 adds 51/255 to joint 1; renormalised by the sum 1 + 0.2
    dense = np.zeros((4, 2))
    for v in range(4):
        for b, w in zip(sm.bone_indices[v], sm.bone_weights[v], strict=True):
            dense[v, sm.joints[b]] += w
    expected = np.array([[1.0, 0.2], [1.0, 0.2], [0.0, 1.2], [0.0, 1.2]]) / 1.2
    assert np.allclose(dense, expected, atol=1e-12)


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d["accessors"][0].update(count=400), "accessors[0]"),
        (lambda d: d["bufferViews"][0].update(byteLength=10**6), "bufferViews[0]"),
        (lambda d: d["meshes"][0]["primitives"][0].update(indices=99), "indices"),
        (lambda d: d["skins"][0].update(joints=[0, 7]), "skins[0].joints[1]"),
        (lambda d: d["nodes"][0].update(children=[1, 1]), "nodes[0].children[1]"),
        (lambda d: d["accessors"][1].update(componentType=1234), "accessors[1].componentType"),
        (
            lambda d: d["animations"][0]["samplers"][0].update(interpolation="BOUNCY"),
            "interpolation",
        ),
        (lambda d: d["meshes"][0]["primitives"][0]["attributes"].pop("POSITION"), "attributes"),
        (
            lambda d: d["nodes"].append({"name": "orphan"}) or d["skins"][0].update(joints=[0, 3]),
            "skins[0].joints[1]",
        ),
        (lambda d: d.update(asset={"version": "1.0"}), "asset.version"),
    ],
)
def test_bad_files_name_the_field(tmp_path, change, field):
    doc = _mini_gltf()
    change(doc)
    with pytest.raises(ParseError) as e:
        read_gltf(_write(tmp_path, doc))
    assert field in str(e.value), str(e.value)


def test_nan_weights_and_out_of_range_joints(tmp_path):
    doc = _mini_gltf()
    buf = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))
    off = doc["bufferViews"][2]["byteOffset"]
    buf[off : off + 4] = np.array([np.nan], np.float32).tobytes()
    doc["buffers"][0]["uri"] = (
        "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()
    )
    with pytest.raises(ParseError, match="non-finite"):
        read_gltf(_write(tmp_path, doc))
    doc = _mini_gltf()
    buf = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))
    off = doc["bufferViews"][1]["byteOffset"]
    buf[off] = 9
    doc["buffers"][0]["uri"] = (
        "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()
    )
    with pytest.raises(ParseError, match="2-joint skin"):
        read_gltf(_write(tmp_path, doc))


def test_external_buffers_stay_in_the_folder(tmp_path):
    doc = _mini_gltf()
    data = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    (tmp_path / "m.bin").write_bytes(data)
    doc["buffers"][0]["uri"] = "m.bin"
    assert read_gltf(_write(tmp_path, doc)).meshes
    doc["buffers"][0]["uri"] = "../m.bin"
    with pytest.raises(ParseError, match="outside"):
        read_gltf(_write(tmp_path, doc))


def test_truncated_and_mutated_glb(shared_data, tmp_path):
    """Mutated versions of the shared GLB files load or raise ParseError naming a field."""
    rng = np.random.default_rng(7)
    outcomes = {"ok": 0, "error": 0}
    for rel in (MODELS["RiggedSimple"], MODELS["RiggedFigure"], MODELS["Fox"]):
        data = (shared_data / rel).read_bytes()
        json_len = struct.unpack_from("<I", data, 12)[0]
        for k in range(40):
            kind = k % 5
            b = bytearray(data)
            if kind == 0:
                b = b[: rng.integers(0, len(b))]
            elif kind == 1:  # garbage in the binary chunk
                i = rng.integers(20 + json_len, len(b))
                b[i : i + 16] = rng.integers(0, 256, 16).astype(np.uint8).tobytes()[: len(b) - i]
            elif kind == 2:  # garbage in the JSON chunk
                i = rng.integers(20, 20 + json_len)
                b[i] = rng.integers(0, 256)
            elif kind == 3:  # NaN floats in the binary chunk
                i = rng.integers(20 + json_len, len(b) - 4) & ~3
                b[i : i + 4] = np.array([np.nan], np.float32).tobytes()
            else:  # a wrong length in the header
                b[8:12] = struct.pack("<I", len(b) + int(rng.integers(1, 100)))
            p = tmp_path / f"m{k}.glb"
            p.write_bytes(bytes(b))
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    read_gltf(p)
                outcomes["ok"] += 1
            except ParseError as exc:
                assert exc.field is not None or exc.line is not None, str(exc)
                outcomes["error"] += 1
    assert outcomes["error"] > 40


# ------------------------------------------------------------------------------ materials


def _glb_image_independently(path, image_index=0):
    """The RGBA pixels of ``images[i]`` of a GLB, read with pygltflib and Pillow directly."""
    import io

    import pygltflib
    from PIL import Image

    g = pygltflib.GLTF2.load(str(path))
    view = g.bufferViews[g.images[image_index].bufferView]
    blob = g.binary_blob()
    raw = blob[view.byteOffset or 0 : (view.byteOffset or 0) + view.byteLength]
    return np.asarray(Image.open(io.BytesIO(raw)).convert("RGBA")), g


@pytest.mark.parametrize("name", ["Fox", "CesiumMan"])
def test_textured_models_have_their_texture_and_uvs(shared_data, name):
    char = load_quiet(shared_data / MODELS[name])
    mesh = char.meshes[0].mesh
    pixels, g = _glb_image_independently(shared_data / MODELS[name])
    assert mesh.material is not None
    assert mesh.material.texture.dtype == np.uint8
    assert np.array_equal(mesh.material.texture, pixels)
    factor = g.materials[0].pbrMetallicRoughness.baseColorFactor
    assert np.allclose(mesh.material.base_color, factor)
    assert mesh.material.name == g.materials[0].name
    # TEXCOORD_0 decoded by hand from its accessor
    acc = g.accessors[g.meshes[0].primitives[0].attributes.TEXCOORD_0]
    view = g.bufferViews[acc.bufferView]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    uv = np.frombuffer(g.binary_blob(), np.float32, acc.count * 2, start).reshape(-1, 2)
    assert np.array_equal(mesh.uvs, uv.astype(np.float64))


@pytest.mark.parametrize(
    "name, colour",
    [
        ("RiggedSimple", [0.27963539958000183, 0.6399999856948853, 0.21094389259815216, 1.0]),
        ("RiggedFigure", [0.800000011920929, 0.800000011920929, 0.800000011920929, 1.0]),
    ],
)
def test_base_colour_factor(shared_data, name, colour):
    mat = load_quiet(shared_data / MODELS[name]).meshes[0].mesh.material
    assert mat.texture is None
    assert np.allclose(mat.base_color, colour, atol=1e-7)


def _png_bytes(pixels):
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(pixels, np.uint8)).save(buf, "PNG")
    return buf.getvalue()


def _textured_mini(tmp_path, image, tex_coord=1):
    """The mini file with a 2x2 texture read through TEXCOORD_``tex_coord``."""
    doc = _mini_gltf()
    uv0 = np.full((4, 2), 0.5, np.float32)
    uv1 = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float32)
    data = uv0.tobytes() + uv1.tobytes()
    doc["buffers"].append(
        {
            "byteLength": len(data),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
        }
    )
    nb = len(doc["buffers"]) - 1
    nv = len(doc["bufferViews"])
    doc["bufferViews"] += [
        {"buffer": nb, "byteOffset": 0, "byteLength": 32},
        {"buffer": nb, "byteOffset": 32, "byteLength": 32},
    ]
    na = len(doc["accessors"])
    doc["accessors"] += [
        {"bufferView": nv, "componentType": 5126, "count": 4, "type": "VEC2"},
        {"bufferView": nv + 1, "componentType": 5126, "count": 4, "type": "VEC2"},
    ]
    prim = doc["meshes"][0]["primitives"][0]
    prim["attributes"].update(TEXCOORD_0=na, TEXCOORD_1=na + 1)
    prim["material"] = 0
    doc["materials"] = [
        {
            "name": "checker",
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.5, 0.25, 1.0, 0.75],
                "baseColorTexture": {"index": 0, "texCoord": tex_coord},
            },
        }
    ]
    doc["textures"] = [{"source": 0}]
    doc["images"] = [image]
    return doc, uv0, uv1


PIXELS = np.array(
    [[[255, 0, 0, 255], [0, 255, 0, 255]], [[0, 0, 255, 255], [255, 255, 255, 128]]], np.uint8
)


@pytest.mark.parametrize("how", ["file", "data-uri"])
def test_texture_from_uri_and_texcoord_set(tmp_path, how):
    png = _png_bytes(PIXELS)
    if how == "file":
        (tmp_path / "tex.png").write_bytes(png)
        image = {"uri": "tex.png"}
    else:
        image = {"uri": "data:image/png;base64," + base64.b64encode(png).decode()}
    doc, uv0, uv1 = _textured_mini(tmp_path, image)
    mesh = read_gltf(_write(tmp_path, doc)).meshes[0].mesh
    assert mesh.material.name == "checker"
    assert np.allclose(mesh.material.base_color, [0.5, 0.25, 1.0, 0.75])
    # row 0 of the texture is the image's top row: red, green; glTF UV (0, 0) is top-left
    assert np.array_equal(mesh.material.texture, PIXELS)
    assert np.array_equal(mesh.uvs, uv1)  # the set the texture names, not TEXCOORD_0
    doc, uv0, _ = _textured_mini(tmp_path, image, tex_coord=0)
    assert np.array_equal(read_gltf(_write(tmp_path, doc)).meshes[0].mesh.uvs, uv0)


def test_undecodable_texture_warns_and_keeps_the_colour(tmp_path):
    doc, _, _ = _textured_mini(
        tmp_path, {"uri": "data:image/png;base64," + base64.b64encode(b"not a png").decode()}
    )
    with pytest.warns(AnimkitWarning, match=r"image cannot be decoded.*\(images\[0\]\)"):
        mesh = read_gltf(_write(tmp_path, doc)).meshes[0].mesh
    assert mesh.material.texture is None
    assert np.allclose(mesh.material.base_color, [0.5, 0.25, 1.0, 0.75])


def test_bad_material_names_the_field(tmp_path):
    doc, _, _ = _textured_mini(tmp_path, {"uri": "missing.png"})
    with pytest.warns(AnimkitWarning, match=r"texture not read.*missing.png.*\(images\[0\]\)"):
        assert read_gltf(_write(tmp_path, doc)).meshes[0].mesh.material.texture is None
    doc, _, _ = _textured_mini(tmp_path, {})
    with pytest.raises(ParseError, match=r"images\[0\]"):
        read_gltf(_write(tmp_path, doc))
    doc, _, _ = _textured_mini(tmp_path, {"uri": "x.png"})
    doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"] = [1, 1]
    with pytest.raises(ParseError, match="baseColorFactor"):
        read_gltf(_write(tmp_path, doc))


@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_writer_keeps_materials(tmp_path, shared_data, ext):
    src = load_quiet(shared_data / MODELS["CesiumMan"])
    out = tmp_path / f"c{ext}"
    animkit.save(src, out)
    back = load_quiet(out).meshes[0].mesh
    mesh = src.meshes[0].mesh
    assert np.array_equal(back.material.texture, mesh.material.texture)
    assert np.allclose(back.material.base_color, mesh.material.base_color)
    assert np.allclose(back.uvs, mesh.uvs)
    assert back.material.name == mesh.material.name


def test_warnings_are_grouped_by_kind(tmp_path):
    """Regression: one file gave a warning line per primitive (morph targets) and per mesh
    (weights); now one line per kind, with the count."""
    doc = _mini_gltf()
    buf = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))
    off = doc["bufferViews"][2]["byteOffset"]
    buf[off : off + 16 * 4] = np.array([[0.5, 0, 0, 0]] * 4, np.float32).tobytes()
    doc["buffers"][0]["uri"] = (
        "data:application/octet-stream;base64," + base64.b64encode(bytes(buf)).decode()
    )
    prim = doc["meshes"][0]["primitives"][0]
    prim["targets"] = [{"POSITION": 0}]
    n = 7
    doc["meshes"] = [{"name": f"m{i}", "primitives": [dict(prim)] * 3} for i in range(n)]
    doc["nodes"] += [{"name": f"skin{i}", "mesh": i, "skin": 0} for i in range(1, n)]
    doc["scenes"][0]["nodes"] += list(range(3, 3 + n - 1))
    doc["animations"][0]["channels"].append({"sampler": 0, "target": {"path": "weights"}})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        char = read_gltf(_write(tmp_path, doc))
    assert len(char.meshes) == 3 * n
    lines = [str(w.message) for w in caught if issubclass(w.category, AnimkitWarning)]
    assert len(lines) == 3, lines
    morph = next(x for x in lines if "morph targets" in x)
    assert f"{3 * n} x" in morph and "and 18 more" in morph
    weights = next(x for x in lines if "renormalised" in x)
    assert f"{3 * n} x" in weights
    assert any("channels skipped" in x for x in lines)


# ------------------------------------------------------------ joint scales -> BVH (robot)


def _robot_gltf(path, *, varying=False):
    """A 5-joint arm whose joints carry scales (a constant 99 on the base, keyed; a constant
    non-uniform (1, 2, 1) on the last joint above a leaf), rotating about several axes; with
    ``varying`` the base's scale keys go from 99 to 50."""
    from scipy.spatial.transform import Rotation

    times = np.arange(7, dtype=np.float32) / 30.0
    rot_a = Rotation.from_euler("zx", np.stack([40 * np.sin(9 * times), 25 * times], 1), True)
    rot_b = Rotation.from_euler("y", (80 * times)[:, None], True)
    scale = np.full((len(times), 3), 99.0, np.float32)
    if varying:
        scale[:, :] = np.linspace(99.0, 50.0, len(times))[:, None]
    blobs = {
        "pos": np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], np.float32),
        "joints": np.zeros((3, 4), np.uint8),
        "weights": np.array([[1, 0, 0, 0]] * 3, np.float32),
        "ibm": np.stack([np.eye(4)] * 5).astype(np.float32),
        "times": times,
        "rot_a": rot_a.as_quat().astype(np.float32),
        "rot_b": rot_b.as_quat().astype(np.float32),
        "scale": scale,
        "ind": np.array([0, 1, 2, 0], np.uint16),
    }
    views, accessors, buf = [], [], b""
    kinds = {
        "pos": ("VEC3", 5126),
        "joints": ("VEC4", 5121),
        "weights": ("VEC4", 5126),
        "ibm": ("MAT4", 5126),
        "times": ("SCALAR", 5126),
        "rot_a": ("VEC4", 5126),
        "rot_b": ("VEC4", 5126),
        "scale": ("VEC3", 5126),
        "ind": ("SCALAR", 5123),
    }
    index = {}
    for key, arr in blobs.items():
        data = arr.tobytes()
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(data)})
        kind, ctype = kinds[key]
        acc = {"bufferView": len(views) - 1, "componentType": ctype, "type": kind}
        acc["count"] = len(arr) if key != "ind" else 3
        if key == "times":
            acc.update(min=[float(times.min())], max=[float(times.max())])
        accessors.append(acc)
        index[key] = len(accessors) - 1
        buf += data + b"\x00" * ((-len(data)) % 4)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 5]}],
        "nodes": [
            {"name": "base", "children": [1], "scale": [99, 99, 99]},
            {"name": "arm", "translation": [0, 0.01, 0], "children": [2]},
            {"name": "fore", "translation": [0, 0.012, 0.002], "children": [3]},
            {"name": "wrist", "translation": [0.003, 0.01, 0], "children": [4], "scale": [1, 2, 1]},
            {"name": "tip", "translation": [0, 0.004, 0.001]},
            {"name": "skin", "mesh": 0, "skin": 0},
        ],
        "meshes": [
            {
                "primitives": [
                    {
                        "attributes": {
                            "POSITION": index["pos"],
                            "JOINTS_0": index["joints"],
                            "WEIGHTS_0": index["weights"],
                        },
                        "indices": index["ind"],
                    }
                ]
            }
        ],
        "skins": [{"joints": [0, 1, 2, 3, 4], "inverseBindMatrices": index["ibm"]}],
        "animations": [
            {
                "name": "move",
                "samplers": [
                    {"input": index["times"], "output": index["rot_a"]},
                    {"input": index["times"], "output": index["rot_b"]},
                    {"input": index["times"], "output": index["scale"]},
                ],
                "channels": [
                    {"sampler": 0, "target": {"node": 1, "path": "rotation"}},
                    {"sampler": 1, "target": {"node": 2, "path": "rotation"}},
                    {"sampler": 2, "target": {"node": 0, "path": "scale"}},
                ],
            }
        ],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [
            {
                "byteLength": len(buf),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode(),
            }
        ],
    }
    path.write_text(json.dumps(doc))
    return path, doc, times, rot_a, rot_b, scale


def _brute_force_positions(doc, t_index, rot_a, rot_b, scale):
    """World positions of the 5 joints at key ``t_index``: 4x4 T R S matrices multiplied down
    the chain (the glTF spec's rule)."""

    def trs(node, rot=None, sc=None):
        m = np.eye(4)
        r = np.eye(3) if rot is None else rot.as_matrix()
        s = np.asarray(sc if sc is not None else node.get("scale", [1, 1, 1]), float)
        m[:3, :3] = r @ np.diag(s)
        m[:3, 3] = node.get("translation", [0, 0, 0])
        return m

    nodes = doc["nodes"]
    mats = [
        trs(nodes[0], sc=scale[t_index]),
        trs(nodes[1], rot=rot_a[t_index]),
        trs(nodes[2], rot=rot_b[t_index]),
        trs(nodes[3]),
        trs(nodes[4]),
    ]
    world = np.eye(4)
    out = []
    for m in mats:
        world = world @ m
        out.append(world[:3, 3].copy())
    return np.array(out)


def test_constant_joint_scales_are_baked_into_bvh_offsets(tmp_path, capsys):
    """Regression: a glTF with joint scales could not be written as BVH ("BVH has no scale
    channels"); constant scales are baked into the offsets, and the BVH's joints are where
    the glTF spec puts them."""
    from animkit.cli import main

    src, doc, times, rot_a, rot_b, scale = _robot_gltf(tmp_path / "robot.gltf")
    out = tmp_path / "robot.bvh"
    assert main(["convert", str(src), str(out)]) == 0, capsys.readouterr().err
    bvh = animkit.load(out)
    assert bvh.scales is None and bvh.num_frames == len(times)
    names = list(bvh.skeleton.names)
    order = [names.index(n) for n in ("base", "arm", "fore", "wrist", "tip")]
    for k in range(len(times)):
        want = _brute_force_positions(doc, k, rot_a, rot_b, scale)
        got = bvh.joint_positions()[k, order]
        assert np.abs(got - want).max() < 1e-5 * np.ptp(want, axis=0).max(), k


def test_varying_joint_scales_name_the_flag(tmp_path, capsys):
    from animkit.cli import main

    src, *_ = _robot_gltf(tmp_path / "robot.gltf", varying=True)
    out = tmp_path / "robot.bvh"
    assert main(["convert", str(src), str(out)]) == 2
    err = capsys.readouterr().err
    assert "--drop-scales" in err and "'base'" in err
    assert not out.exists()
    with pytest.raises(animkit.AnimkitError, match="drop_scales=True"):
        animkit.save(load_quiet(src), tmp_path / "x.bvh")
    assert main(["convert", str(src), str(out), "--drop-scales"]) == 0
    assert animkit.load(out).num_frames == 7


def test_non_uniform_scale_above_a_rotating_joint_is_refused(tmp_path, capsys):
    """A (2, 1, 1) scale on a joint whose descendants rotate would need a shear: refused,
    naming the flag, rather than written wrong."""
    from animkit.cli import main

    src, doc, *_ = _robot_gltf(tmp_path / "robot.gltf")
    doc["nodes"][1]["scale"] = [2, 1, 1]  # fore turns about Y, which (1, 2, 1) would commute with
    src.write_text(json.dumps(doc))
    assert main(["convert", str(src), str(tmp_path / "r.bvh")]) == 2
    err = capsys.readouterr().err
    assert "cannot be baked" in err and "--drop-scales" in err


# ------------------------------------------------------------------------- load_motion


def test_load_motion_gltf_clip_by_name_and_index(shared_data):
    """Against three.js: the Walk clip sampled at 5 fps hits its reference times 0, .2, .4, .6."""
    ref = json.loads(
        (shared_data / "reference/gltf_skinning_threejs/Fox_skinned_ref.json").read_text()
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnimkitWarning)
        by_index = animkit.load_motion(shared_data / MODELS["Fox"], ref["clip_index"], fps=5)
        by_name = animkit.load_motion(shared_data / MODELS["Fox"], "Walk", fps=5)
        first = animkit.load_motion(shared_data / MODELS["Fox"])
    assert isinstance(by_index, animkit.Motion) and by_index.name == "Walk"
    assert first.name == "Survey" and first.fps == pytest.approx(24, rel=1e-5)
    assert np.array_equal(by_index.joint_positions(), by_name.joint_positions())
    names = list(by_index.skeleton.names)
    for k, sample in enumerate(ref["samples"]):
        assert by_index.times[k] == pytest.approx(sample["time_s"])
        idx = [names.index(n) for n in sample["joint_names"]]
        mats = np.asarray(sample["joint_world_matrices_colmajor"]).reshape(-1, 4, 4)
        theirs = mats[:, 3, :3]  # column-major: the translation is the last column
        assert np.abs(by_index.joint_positions()[k, idx] - theirs).max() < 1e-4 * 80


def test_load_motion_errors(shared_data):
    with pytest.raises(animkit.MotionError, match="Dance"):
        animkit.load_motion(shared_data / MODELS["Fox"], "Dance")
    with pytest.raises(animkit.MotionError, match="no animation 7"):
        animkit.load_motion(shared_data / MODELS["Fox"], 7)
    with pytest.raises(animkit.MotionError, match="one motion"):
        animkit.load_motion(shared_data / "bvh/bvh-toolbox/walk01.bvh", "Walk")
    with pytest.raises(animkit.MotionError, match="no animation"):
        animkit.load_motion(shared_data / "gltf/delfem2/rig_transfer_from_bvh.glb")


def test_load_motion_bvh_amc_builtin(shared_data):
    bvh = animkit.load_motion(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    ref = json.loads((shared_data / "reference/bvh_world_positions_blender/01_01.json").read_text())
    names = list(bvh.skeleton.names)
    ours = bvh.joint_positions()[ref["frames"]][:, [names.index(n) for n in ref["joints"]]]
    assert np.abs(ours - np.asarray(ref["positions"])).max() < 1e-4 * 27
    amc = animkit.load_motion(shared_data / "asf_amc/cmu/01_01.amc")
    assert isinstance(amc, animkit.Motion) and amc.num_frames == 2751
    # MANIFEST: BVH frame k's root translation equals AMC frame k (1-based) for k = 1..2751
    assert np.abs(amc.root_positions - bvh.root_positions[1:]).max() <= 5e-5 + 1e-12
    walk = animkit.load_motion("builtin:walk", fps=60)
    assert isinstance(walk, animkit.Motion) and walk.fps == pytest.approx(60)


def test_a_motion_saved_to_glb_loads_back_as_a_motion(shared_data, tmp_path):
    """Regression: a Motion saved to .glb came back as a mesh-less Character."""
    src = animkit.load(shared_data / "bvh/bvh-toolbox/walk01.bvh")
    animkit.save(src, tmp_path / "walk.glb")
    back = animkit.load_motion(tmp_path / "walk.glb")
    assert isinstance(back, animkit.Motion)
    assert back.skeleton.names == src.skeleton.names
    assert back.num_frames == src.num_frames
    assert back.frame_time == pytest.approx(src.frame_time, rel=1e-6)
    # float32 storage: within 1e-5 of the body's height
    assert np.abs(back.joint_positions() - src.joint_positions()).max() < 1e-5 * 180


def test_smooth_keyframe_curves_are_written_as_cubic_splines(tmp_path):
    # regression: "hermite"/"squad" tracks were written as LINEAR without a word
    from animkit.data import load_default

    wave = load_default().motions["wave"]
    smooth = animkit.KeyframeMotion.from_motion(
        wave.to_motion(10), np.arange(0, 20, 3), interpolation="squad"
    )
    animkit.save(smooth, tmp_path / "w.glb")
    back = animkit.load_motion(tmp_path / "w.glb", fps=None)
    times = np.linspace(smooth.start_time, smooth.start_time + smooth.duration, 97)
    ours = animkit.kinematics.joint_positions_arrays(smooth.skeleton, *smooth.sample_arrays(times))
    raw = animkit.load(tmp_path / "w.glb")
    clip = raw.motions[0] if hasattr(raw, "motions") else raw
    theirs = animkit.kinematics.joint_positions_arrays(clip.skeleton, *clip.sample_arrays(times))
    h = smooth.skeleton.height()
    # the linear reading of the same keys is off by far more than the cubic one
    lin = animkit.KeyframeMotion.from_motion(wave.to_motion(10), np.arange(0, 20, 3))
    lin_p = animkit.kinematics.joint_positions_arrays(lin.skeleton, *lin.sample_arrays(times))
    err = np.abs(theirs - ours).max() / h
    assert err < 0.2 * np.abs(lin_p - ours).max() / h
    assert err < 2e-3
    assert back.num_frames >= 2
