"""Skinning: kernels against a direct formula, batch path, DQS properties, built-in character."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import animkit
from animkit import rotations as R
from animkit.data import load_character, load_rigid_character
from animkit.data.body_mesh import BODY_FILE, GENERATOR_VERSION, generate_body, load_body
from animkit.skinning import (
    Mesh,
    SkinnedMesh,
    SkinningError,
    dual_quaternion_skinning,
    linear_blend_skinning,
    normalize_weights,
)


def random_setup(rng, f=3, b=6, v=200, k=4):
    q = R.quat_normalize(rng.normal(size=(f, b, 4)))
    bones = np.concatenate([R.quat_to_matrix(q), rng.normal(size=(f, b, 3, 1))], axis=-1)
    idx = rng.integers(0, b, (v, k))
    w = rng.random((v, k))
    w /= w.sum(axis=1, keepdims=True)
    verts = rng.normal(size=(v, 3))
    nrm = R.quat_apply(R.quat_normalize(rng.normal(size=(v, 4))), [0.0, 0.0, 1.0])
    return bones, idx, w, verts, nrm


def naive_lbs(bones, idx, w, verts):
    m = bones[:, idx]  # (F, V, K, 3, 4)
    p = np.einsum("fvkij,vj->fvki", m[..., :3], verts) + m[..., 3]
    return np.einsum("vk,fvki->fvi", w, p)


def test_lbs_matches_formula_single_and_batch():
    rng = np.random.default_rng(0)
    for f in (1, 3, 20):  # one frame, a few, a clip (all through the compiled loop)
        bones, idx, w, verts, nrm = random_setup(rng, f=f)
        pos, n = linear_blend_skinning(bones, idx, w, verts, nrm)
        assert np.allclose(pos, naive_lbs(bones, idx, w, verts), atol=1e-10)
        lin = np.einsum("vk,fvkij->fvij", w, bones[:, idx][..., :3])
        ref_n = np.einsum("fvij,vj->fvi", lin, nrm)
        ref_n /= np.linalg.norm(ref_n, axis=-1, keepdims=True)
        assert np.allclose(n, ref_n, atol=1e-10)
    p32 = linear_blend_skinning(bones, idx, w, verts, dtype=np.float32)  # matrix product
    assert np.allclose(p32, naive_lbs(bones, idx, w, verts), atol=1e-4)


def test_rigid_influence_is_exact_for_both_methods():
    rng = np.random.default_rng(1)
    bones, idx, w, verts, _ = random_setup(rng, f=2, k=1)
    w = np.ones_like(w)
    ref = naive_lbs(bones, idx, w, verts)
    assert np.allclose(linear_blend_skinning(bones, idx, w, verts), ref, atol=1e-10)
    assert np.allclose(dual_quaternion_skinning(bones, idx, w, verts), ref, atol=1e-10)


def test_dqs_avoids_candy_wrapper():
    """Two bones, the second twisted 180 degrees about the shared axis: LBS collapses the
    vertices halfway to the axis, DQS keeps their distance."""
    theta = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    verts = np.stack([np.zeros(16), np.cos(theta), np.sin(theta)], axis=1)  # ring around X
    idx = np.tile([0, 1], (16, 1))
    w = np.full((16, 2), 0.5)
    twist = R.quat_to_matrix(R.quat_from_axis_angle([1.0, 0, 0], np.pi * 0.999))
    bones = np.zeros((1, 2, 3, 4))
    bones[0, 0, :, :3] = np.eye(3)
    bones[0, 1, :, :3] = twist
    lbs = linear_blend_skinning(bones, idx, w, verts)[0]
    dqs = dual_quaternion_skinning(bones, idx, w, verts)[0]
    r_lbs = np.linalg.norm(lbs[:, 1:], axis=1)
    r_dqs = np.linalg.norm(dqs[:, 1:], axis=1)
    assert r_lbs.max() < 0.05  # collapsed
    assert np.allclose(r_dqs, 1.0, atol=1e-6)  # volume kept


def test_normalize_weights_and_validation():
    with pytest.warns(UserWarning, match="renormalised"):
        _idx, w = normalize_weights([[0, 1], [1, 0]], [[0.1, 0.1], [0.5, 0.5]])
    assert np.allclose(w.sum(axis=1), 1.0)
    _, w0 = normalize_weights([[2, 1]], [[0.0, 0.0]], warn=False)
    assert np.allclose(w0, [[1.0, 0.0]])
    with pytest.raises(SkinningError, match="non-finite"):
        normalize_weights([[0]], [[np.nan]])
    with pytest.raises(SkinningError, match="negative"):
        normalize_weights([[0, 1]], [[1.5, -0.5]])
    mesh = Mesh.make("m", np.zeros((2, 3)), np.zeros((0, 3)))
    with pytest.raises(SkinningError, match="bone"):
        SkinnedMesh.make(mesh, [0], np.eye(4)[None], [[3], [0]], [[1.0], [1.0]])
    with pytest.raises(SkinningError, match="face index"):
        Mesh.make("bad", np.zeros((3, 3)), [[0, 1, 5]])


@pytest.fixture(scope="module")
def character():
    return load_character()


def test_builtin_body_mesh(character):
    sm = character.meshes[0]
    v, f = sm.mesh.vertices, sm.mesh.faces
    assert 5000 <= len(v) <= 20000
    # one closed piece: every edge shared by exactly two triangles, genus 0
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2)
    assert len(v) - len(counts) + len(f) == 2
    # human-sized and standing on the ground, arms out (T-pose)
    lo, hi = sm.mesh.bounds()
    assert abs(lo[1]) < 0.02 and 1.65 < hi[1] < 1.8 and hi[0] - lo[0] > 1.6
    assert sm.num_influences == 4 and np.allclose(sm.bone_weights.sum(axis=1), 1.0, atol=1e-6)


def test_builtin_weights_are_smooth(character):
    """Across every mesh edge the weight vectors change little (no hard seams at joints)."""
    sm = character.meshes[0]
    n = len(character.skeleton)
    dense = sm.weight_matrix(n).toarray()
    f = sm.mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    jump = np.abs(dense[e[:, 0]] - dense[e[:, 1]]).sum(axis=1)
    assert np.percentile(jump, 99) < 0.25
    assert jump.max() < 1.0
    # the knee region blends thigh and shin
    knee = character.rest_posture.joint_positions()[character.skeleton.index("left_shin")]
    near = np.linalg.norm(sm.mesh.vertices - knee, axis=1) < 0.06
    names = character.skeleton.names
    thigh, shin = names.index("left_thigh"), names.index("left_shin")
    assert dense[near][:, thigh].max() > 0.3 and dense[near][:, shin].max() > 0.3


def test_builtin_skinning_follows_the_skeleton(character):
    walk = character.motion("walk").to_motion(30)
    verts = character.skin(walk[::10])[0]
    joints = walk[::10].joint_positions()
    sk = character.skeleton
    rest_v = character.skin()[0]
    for name in ("head", "left_hand", "right_foot"):
        j = sk.index(name)
        near = np.argsort(
            np.linalg.norm(rest_v - character.rest_posture.joint_positions()[j], axis=1)
        )[:30]
        assert np.all(np.linalg.norm(verts[:, near].mean(axis=1) - joints[:, j], axis=1) < 0.08), (
            name
        )


def test_shipped_body_is_what_the_generator_makes():
    shipped = load_body()
    assert int(shipped["version"]) == GENERATOR_VERSION and BODY_FILE.exists()
    fresh = generate_body(float(shipped["voxel"]))
    assert fresh["faces"].shape == shipped["faces"].shape
    assert np.array_equal(fresh["faces"], shipped["faces"])
    assert np.allclose(fresh["vertices"], shipped["vertices"], atol=1e-6)
    assert np.array_equal(fresh["joint_indices"], shipped["joint_indices"])
    assert np.allclose(fresh["joint_weights"], shipped["joint_weights"], atol=1e-5)


def test_rigid_parts_model():
    rig = load_rigid_character()
    sm = rig.meshes[0]
    assert sm.num_influences == 1
    pose = rig.motion("wave").posture_at(1.0)
    verts = rig.skin(pose)[0]
    frames = pose.forward_kinematics()
    # every vertex keeps its position in its segment's frame
    seg = sm.joints[sm.bone_indices[:, 0]]
    rest_frames = rig.rest_posture.forward_kinematics()
    local = np.einsum(
        "vji,vj->vi", rest_frames.rotations[seg], sm.mesh.vertices - rest_frames.positions[seg]
    )
    back = np.einsum("vij,vj->vi", frames.rotations[seg], local) + frames.positions[seg]
    assert np.allclose(verts, back, atol=1e-9)


def test_planar_batch_with_caller_buffers():
    rng = np.random.default_rng(3)
    bones, idx, w, verts, nrm = random_setup(rng, f=12)
    from animkit.skinning import lbs_batch_planar

    out_p = np.empty((12, 3, len(verts)), np.float32)
    out_n = np.empty((12, 3, len(verts)), np.float32)
    p, n = lbs_batch_planar(
        bones, idx, w, verts, nrm, dtype=np.float32, out_positions=out_p, out_normals=out_n
    )
    assert p is out_p and n is out_n
    ref_p, ref_n = linear_blend_skinning(bones[:3], idx, w, verts, nrm)  # kernel path
    assert np.allclose(p[:3].transpose(0, 2, 1), ref_p, atol=1e-4)
    assert np.allclose(n[:3].transpose(0, 2, 1), ref_n, atol=1e-4)
    with pytest.raises(SkinningError, match="out_positions"):
        lbs_batch_planar(
            bones, idx, w, verts, dtype=np.float32, out_positions=np.empty((2, 3, 3), np.float32)
        )


def _dq_mul(a, b):
    """Quaternion product (w, x, y, z), written out."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def independent_dqs(bones, idx, w, verts):
    """Kavan et al. 2007 from scratch: scipy's quaternion of each bone's rotation, dual part
    0.5 (0, t) q, blend with signs taken against the vertex's first influence, normalise,
    then rotate and translate."""

    f, b = bones.shape[:2]
    real = Rotation.from_matrix(bones[..., :3].reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    real = real.reshape(f, b, 4)
    t = np.concatenate([np.zeros((f, b, 1)), bones[..., 3]], axis=-1)
    dual = 0.5 * _dq_mul(t, real)
    out = np.zeros((f, len(verts), 3))
    for fi in range(f):
        r = real[fi][idx]  # (V, K, 4)
        d = dual[fi][idx]
        sign = np.sign(np.sum(r * r[:, :1], axis=-1, keepdims=True))
        br = np.sum(w[..., None] * sign * r, axis=1)
        bd = np.sum(w[..., None] * sign * d, axis=1)
        n = np.linalg.norm(br, axis=-1, keepdims=True)
        br, bd = br / n, bd / n
        conj = br * np.array([1.0, -1, -1, -1])
        trans = 2.0 * _dq_mul(bd, conj)[:, 1:]
        rot = Rotation.from_quat(br[:, [1, 2, 3, 0]])
        out[fi] = rot.apply(verts) + trans
    return out


def test_dqs_matches_an_independent_dual_quaternion_blend():
    """Regression for a test that let DQS be 10% of the model's size away from LBS."""
    rng = np.random.default_rng(11)
    f, b, v, k = 4, 7, 300, 4
    axis = rng.normal(size=(f, b, 3))
    angle = rng.uniform(-1.2, 1.2, size=(f, b, 1))  # within 70 degrees of each other's
    q = R.quat_normalize(np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], -1))
    q = q * rng.choice([-1.0, 1.0], size=(f, b, 1))  # q and -q: the same rotation
    bones = np.concatenate([R.quat_to_matrix(q), rng.normal(size=(f, b, 3, 1))], axis=-1)
    idx = rng.integers(0, b, (v, k))
    w = rng.random((v, k)) + 0.05
    w /= w.sum(axis=1, keepdims=True)
    order = np.argsort(-w, axis=1)  # largest first, as SkinnedMesh stores them
    idx = np.take_along_axis(idx, order, 1)
    w = np.take_along_axis(w, order, 1)
    verts = rng.normal(size=(v, 3))
    ours = dual_quaternion_skinning(bones, idx, w, verts)
    theirs = independent_dqs(bones, idx, w, verts)
    assert np.abs(ours - theirs).max() < 1e-9
    assert np.abs(ours - naive_lbs(bones, idx, w, verts)).max() > 1e-2  # DQS is not LBS here


def test_character_clip_skinning_matches_the_formula(character):
    """A whole clip (29 frames) skinned at once, against the LBS formula written out over
    the FK world matrices and the inverse bind matrices, frame by frame."""
    clip = character.motion("walk").to_motion(30)[:29]
    sm = character.meshes[0]
    ours = character.skin(clip)[0]
    assert ours.shape == (29, sm.mesh.num_vertices, 3)
    mats = clip.forward_kinematics().matrices  # (F, J, 4, 4)
    bones = mats[:, sm.joints] @ sm.inverse_bind  # (F, B, 4, 4)
    ref = naive_lbs(bones[..., :3, :], sm.bone_indices, sm.bone_weights, sm.mesh.vertices)
    assert np.abs(ours - ref).max() < 1e-9
    ours_n = character.skin(clip, normals=True)[0][1]
    lin = np.einsum("vk,fvkij->fvij", sm.bone_weights, bones[:, sm.bone_indices][..., :3, :3])
    ref_n = np.einsum("fvij,vj->fvi", lin, sm.mesh.normals)
    ref_n /= np.linalg.norm(ref_n, axis=-1, keepdims=True)
    assert np.abs(ours_n - ref_n).max() < 1e-9


# ------------------------------------------------------------------------------ bind


def _renamed_bvh(text: str, rename) -> str:
    import re

    return re.sub(
        r"^(\s*(?:ROOT|JOINT)\s+)(\S+)",
        lambda m: m.group(1) + rename(m.group(2)),
        text,
        flags=re.M,
    )


def test_bind_matches_names_across_case_and_prefixes(shared_data, tmp_path):
    """Regression: ``mixamorig:Hips`` did not match ``Hips`` (only case was ignored), so a
    Mixamo-named motion bound to nothing. The renamed file binds exactly like the original."""
    rig = animkit.load(shared_data / "gltf/delfem2/rig_transfer_from_bvh.glb")
    src = shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh"
    text = src.read_text()
    (tmp_path / "mixamo.bvh").write_text(_renamed_bvh(text, lambda n: "mixamorig:" + n.lower()))
    (tmp_path / "bip.bvh").write_text(_renamed_bvh(text, lambda n: "Bip01_" + n.upper()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = rig.bind(animkit.load(src))
        for name in ("mixamo.bvh", "bip.bvh"):
            other = rig.bind(animkit.load(tmp_path / name))
            assert np.abs(other.joint_positions() - ref.joint_positions()).max() < 1e-9, name


def test_bind_names_the_unmatched_joints_and_follows_the_motion(character, shared_data):
    """Regression: a motion matching only some joints played a mostly frozen rest pose with
    no word; now a warning names the joints left at rest. The matched joints' world
    orientations change with the motion exactly as the source's do (scipy as the oracle)."""
    walk = animkit.load(shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh")[::20]
    with pytest.warns(animkit.AnimkitWarning, match=r"keep their rest pose: pelvis, chest"):
        bound = character.bind(walk)
    pairs = [("left_hand", "LeftHand"), ("head", "Head"), ("left_forearm", "LeftForeArm")]
    src_rest = Rotation.from_matrix(
        animkit.Posture.rest(walk.skeleton).forward_kinematics().rotations
    )
    dst_rest = Rotation.from_matrix(character.rest_posture.forward_kinematics().rotations)
    src_w = walk.forward_kinematics().rotations
    dst_w = bound.forward_kinematics().rotations
    for d, s in pairs:
        i, j = character.skeleton.index(d), walk.skeleton.index(s)
        for f in range(walk.num_frames):
            delta_src = Rotation.from_matrix(src_w[f, j]) * src_rest[j].inv()
            delta_dst = Rotation.from_matrix(dst_w[f, i]) * dst_rest[i].inv()
            assert (delta_src * delta_dst.inv()).magnitude() < 1e-9, (d, f)


def test_bind_with_no_matching_name_fails(character, shared_data):
    sin = animkit.load(shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh")
    with pytest.raises(animkit.MotionError, match=r"no joint of the character matches.*mapping"):
        character.bind(sin)
    # a mapping makes it work (the other joints named as left at rest)
    with pytest.warns(animkit.AnimkitWarning, match="20 of 21 joints"):
        bound = character.bind(sin, {"base": "pelvis"})
    assert bound.skeleton is character.skeleton and bound.num_frames == sin.num_frames


def test_match_joint_names():
    from animkit.skinning import match_joint_names

    src = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:LeftArm", "mixamorig:RightArm"]
    assert match_joint_names(src, ["Hips", "spine", "Left_Arm", "chest"]).tolist() == [0, 1, 2, -1]
    assert match_joint_names(["Chest", "chest"], ["CHEST"]).tolist() == [-1]  # ambiguous
    assert match_joint_names(["Chest", "chest"], ["chest"]).tolist() == [1]  # exact first
    assert match_joint_names(
        ["Bip01 Pelvis", "Bip01 Spine", "Bip01 L Thigh"], ["pelvis", "L Thigh"]
    ).tolist() == [0, 2]
