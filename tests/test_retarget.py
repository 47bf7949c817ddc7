"""Retargeting (animkit.retarget) on the shared mocap.

Oracles: the delfem2 copy of CMU 01_01 (the same capture with other names and offsets: its own
motion gives the bone directions the retargeted motion must have), bone directions and lengths
computed here from forward kinematics and the skeletons' offsets, hand-written joint tables for
the naming conventions, and an A-pose rest made here by turning the built-in arms.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from animkit.body import body_root
from animkit.cli import main
from animkit.contacts import find_feet, foot_contacts, foot_sliding
from animkit.data import builtin_motion, humanoid_skeleton
from animkit.errors import AnimkitWarning, MotionError
from animkit.io import load
from animkit.motion import Motion, Posture
from animkit.retarget import guess_mapping, retarget, retarget_report
from animkit.rotations import quat_from_axis_angle, quat_mul
from animkit.skeleton import Skeleton

CMU = "bvh/cmu_cgspeed_fairmotion/01_01.bvh"
DELFEM = "bvh/cmu_cgspeed_delfem2/jump.bvh"
BANDAI = "bvh/bandai_namco/dataset-1_walk_normal_002.bvh"

# (source bone, target bone) as (parent joint, child joint) pairs: the articulated limbs
CMU_LIMBS = [
    ("LeftUpLeg", "LeftLeg"),
    ("LeftLeg", "LeftFoot"),
    ("RightUpLeg", "RightLeg"),
    ("RightLeg", "RightFoot"),
    ("LeftArm", "LeftForeArm"),
    ("LeftForeArm", "LeftHand"),
    ("RightArm", "RightForeArm"),
    ("RightForeArm", "RightHand"),
    ("Neck1", "Head"),
]
HUMANOID_LIMBS = [
    ("left_thigh", "left_shin"),
    ("left_shin", "left_foot"),
    ("right_thigh", "right_shin"),
    ("right_shin", "right_foot"),
    ("left_upper_arm", "left_forearm"),
    ("left_forearm", "left_hand"),
    ("right_upper_arm", "right_forearm"),
    ("right_forearm", "right_hand"),
    ("neck", "head"),
]
BANDAI_LIMBS = [
    ("UpperLeg_L", "LowerLeg_L"),
    ("LowerLeg_L", "Foot_L"),
    ("UpperLeg_R", "LowerLeg_R"),
    ("LowerLeg_R", "Foot_R"),
    ("UpperArm_L", "LowerArm_L"),
    ("LowerArm_L", "Hand_L"),
    ("UpperArm_R", "LowerArm_R"),
    ("LowerArm_R", "Hand_R"),
    ("Neck", "Head"),
]


@pytest.fixture(scope="module")
def cmu(shared_data) -> Motion:
    return load(shared_data / CMU)


@pytest.fixture(scope="module")
def delfem(shared_data) -> Motion:
    return load(shared_data / DELFEM)


@pytest.fixture(scope="module")
def bandai(shared_data) -> Motion:
    return load(shared_data / BANDAI)


def _angles(ma: Motion, bones_a, mb: Motion, bones_b) -> np.ndarray:
    """``(F, bones)`` angles in degrees between the world bone vectors of two motions."""
    pa, pb = ma.joint_positions(), mb.joint_positions()
    ia = [(ma.skeleton.index(a), ma.skeleton.index(b)) for a, b in bones_a]
    ib = [(mb.skeleton.index(a), mb.skeleton.index(b)) for a, b in bones_b]
    da = np.stack([pa[:, c] - pa[:, p] for p, c in ia], axis=1)
    db = np.stack([pb[:, c] - pb[:, p] for p, c in ib], axis=1)
    cos = np.sum(da * db, -1) / (np.linalg.norm(da, axis=-1) * np.linalg.norm(db, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _leg(sk: Skeleton, shin: str, foot: str) -> float:
    """Thigh + shin length from the offsets, the mean of both sides (``shin``/``foot`` name
    the left side; the right's names swap Left/Right, _L/_R, left_/right_)."""
    out = []
    for a, b in ((shin, foot), (_right(shin), _right(foot))):
        out.append(
            np.linalg.norm(sk.offsets[sk.index(a)]) + np.linalg.norm(sk.offsets[sk.index(b)])
        )
    return float(np.mean(out))


def _sliding(m: Motion, contacts: np.ndarray, feet: list) -> float:
    """Mean horizontal (x, z) speed of the feet over frame pairs in contact at both."""
    p = m.joint_positions()[:, feet][:, :, [0, 2]]
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1) / m.frame_time
    both = contacts[1:] & contacts[:-1]
    return float(step[both].mean())


def _height(m: Motion) -> float:
    """Body height: the median over frames of the joints' vertical (Y) extent."""
    return float(np.median(np.ptp(m.joint_positions()[..., 1], axis=1)))


def _right(name: str) -> str:
    return name.replace("Left", "Right").replace("_L", "_R").replace("left_", "right_")


# ---------------------------------------------------------------------------- mappings

EXPECTED_PAIRS = {
    # file: {source joint: built-in humanoid joint}
    CMU: {
        "Hips": "pelvis",
        "LeftUpLeg": "left_thigh",
        "LeftLeg": "left_shin",
        "LeftFoot": "left_foot",
        "LeftToeBase": "left_toes",
        "RightUpLeg": "right_thigh",
        "LeftShoulder": "left_clavicle",
        "LeftArm": "left_upper_arm",
        "LeftForeArm": "left_forearm",
        "RightHand": "right_hand",
        "Head": "head",
        "Spine1": "chest",
    },
    BANDAI: {
        "Hips": "pelvis",
        "UpperLeg_L": "left_thigh",
        "LowerLeg_L": "left_shin",
        "Foot_L": "left_foot",
        "Toes_R": "right_toes",
        "Shoulder_L": "left_clavicle",
        "UpperArm_L": "left_upper_arm",
        "LowerArm_R": "right_forearm",
        "Hand_R": "right_hand",
        "Chest": "chest",
        "Neck": "neck",
    },
    "bvh/mixamo_via_bvh-python/test_freebvh.bvh": {
        "mixamorig:Hips": "pelvis",
        "mixamorig:LeftUpLeg": "left_thigh",
        "mixamorig:RightLeg": "right_shin",
        "mixamorig:LeftToeBase": "left_toes",
        "mixamorig:LeftShoulder": "left_clavicle",
        "mixamorig:LeftArm": "left_upper_arm",
        "mixamorig:RightForeArm": "right_forearm",
        "mixamorig:Spine2": "chest",
        "mixamorig:Head": "head",
    },
    "bvh/makehuman/walk1.bvh": {
        "Root": "pelvis",  # MakeHuman's "Hips" is a helper below Root that carries the legs
        "UpLeg_L": "left_thigh",
        "LoLeg_R": "right_shin",
        "Foot_L": "left_foot",
        "Toe_R": "right_toes",
        "Clavicle_L": "left_clavicle",
        "UpArm_L": "left_upper_arm",
        "LoArm_R": "right_forearm",
        "Hand_L": "left_hand",
        "Head": "head",
    },
    "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh": {
        "LeftCollar": "left_clavicle",
        "LeftShoulder": "left_upper_arm",  # with a collar, "shoulder" is the upper arm
        "LeftElbow": "left_forearm",
        "LeftWrist": "left_hand",
        "LeftHip": "left_thigh",
        "RightKnee": "right_shin",
        "RightAnkle": "right_foot",
    },
    "asf_amc/cmu/01.asf": {
        "root": "pelvis",
        "lfemur": "left_thigh",
        "rtibia": "right_shin",
        "lfoot": "left_foot",
        "lhumerus": "left_upper_arm",
        "rradius": "right_forearm",
        "lwrist": "left_hand",
        "lclavicle": "left_clavicle",
    },
}


@pytest.mark.parametrize("rel", sorted(EXPECTED_PAIRS))
def test_guess_mapping_conventions(shared_data, rel):
    src = load(shared_data / rel)
    got = guess_mapping(src, humanoid_skeleton())
    for a, b in EXPECTED_PAIRS[rel].items():
        assert got.get(a) == b, (a, got.get(a), b)
    assert len(set(got.values())) == len(got)  # one source joint per target joint
    # the reverse direction pairs the same joints
    back = guess_mapping(humanoid_skeleton(), src)
    for a, b in EXPECTED_PAIRS[rel].items():
        assert back.get(b) == a


def test_guess_mapping_between_files(cmu, delfem, bandai):
    assert guess_mapping(humanoid_skeleton(), humanoid_skeleton()) == {
        n: n for n in humanoid_skeleton().names
    }
    m = guess_mapping(cmu, delfem)  # same names: all but the renamed finger joints
    assert m["LHipJoint"] == "LHipJoint" and m["Neck"] == "Neck" and m["RThumb"] == "RThumb"
    assert "LFingers" not in m and len(m) == 29
    b = guess_mapping(cmu, bandai.skeleton)
    assert b["Hips"] == "Hips" and b["LeftLeg"] == "LowerLeg_L" and "joint_Root" not in b.values()
    assert b["LowerBack"] == "Spine" and b["Spine1"] == "Chest" and b["Neck1"] == "Neck"


def test_guess_mapping_without_names(shared_data, cmu):
    # the built-in humanoid with its names replaced: the hierarchy and rest pose alone
    sk = humanoid_skeleton()
    anon = sk.renamed({n: f"j{i}" for i, n in enumerate(sk.names)})
    assert guess_mapping(anon, sk) == {f"j{i}": n for i, n in enumerate(sk.names)}
    # CesiumMan's joints are node_N: legs node_3..6 and node_7..10, arms node_13..15 and
    # node_16..18; its toes point to +X, so its left (up x forward) is -Z: node_7 and node_16
    with warnings.catch_warnings():  # its skin weights are renormalised, said by a warning
        warnings.simplefilter("ignore", AnimkitWarning)
        cesium = load(shared_data / "gltf/khronos_via_delfem2/CesiumMan.glb")
    m = guess_mapping(cmu, cesium)
    expect = {
        "Hips": "node_2",
        "LeftUpLeg": "node_7",
        "LeftLeg": "node_8",
        "LeftFoot": "node_9",
        "RightUpLeg": "node_3",
        "RightFoot": "node_5",
        "LeftArm": "node_16",
        "LeftForeArm": "node_17",
        "LeftHand": "node_18",
        "RightArm": "node_13",
        "RightHand": "node_15",
    }
    assert {k: m.get(k) for k in expect} == expect
    # and the motion plays on the character's rest posture with the limbs' directions
    res = retarget(cmu, cesium, pin_feet=False)
    src = [("LeftUpLeg", "LeftLeg"), ("LeftLeg", "LeftFoot"), ("RightArm", "RightForeArm")]
    dst = [("node_7", "node_8"), ("node_8", "node_9"), ("node_13", "node_14")]
    assert _angles(cmu, src, res, dst).max() < 1e-3


# ---------------------------------------------------------------------------- the oracle pair


def test_cmu_onto_delfem2_matches_its_own_motion(cmu, delfem):
    sk = delfem.skeleton
    bones = [(sk.names[sk.parents[j]], sk.names[j]) for j in range(1, len(sk))]
    bones = [(p, c) for p, c in bones if np.linalg.norm(sk.offsets[sk.index(c)]) > 1e-9]
    plain = retarget(cmu, sk, pin_feet=False)
    ang = _angles(delfem, bones, plain, bones)[1:]  # frame 0: the files' T-poses differ
    assert ang.max() < 1e-3
    # the path: scaled by the leg-length ratio computed from the offsets
    ratio = _leg(sk, "LeftLeg", "LeftFoot") / _leg(cmu.skeleton, "LeftLeg", "LeftFoot")
    dx = plain.root_positions - plain.root_positions[0]
    dx_own = delfem.root_positions - delfem.root_positions[0]
    np.testing.assert_allclose(dx, dx_own * ratio, atol=1e-6 * sk.height())
    # the default pins the feet to the source's own (scaled) foot path over its contacts:
    # for this proportionally scaled skeleton the leg IK changes nothing
    kept = retarget(cmu, sk)
    assert _angles(delfem, bones, kept, bones)[1:].max() < 1e-3
    # "fixed": each planted foot held still; the legs move, everything else stays; sliding drops
    pinned = retarget(cmu, sk, pin_feet="fixed")
    ang = _angles(delfem, bones, pinned, bones)[1:]
    legs = [k for k, (p, _) in enumerate(bones) if "Leg" in p or "Foot" in p]
    rest = [k for k in range(len(bones)) if k not in legs]
    assert ang[:, rest].max() < 1e-3
    assert ang[:, legs].mean() < 1.5 and np.percentile(ang[:, legs], 99) < 12.0
    feet = find_feet(cmu.skeleton)
    c = foot_contacts(cmu, feet)
    src = foot_sliding(cmu, c, feet)
    res = foot_sliding(pinned, c, [sk.index(cmu.skeleton.names[j]) for j in feet])
    assert res < 0.5 * src
    print(
        f"CMU -> delfem2 jump: leg bones {ang[:, legs].mean():.2f} deg mean; sliding "
        f"{src:.3f} -> {res:.3f} units/s"
    )


# ---------------------------------------------------------------------------- other skeletons


@pytest.mark.parametrize("which", ["humanoid", "bandai"])
def test_cmu_onto_other_skeletons(cmu, bandai, which):
    if which == "humanoid":
        sk, limbs, hips, legs = (
            humanoid_skeleton(),
            HUMANOID_LIMBS,
            "pelvis",
            ("left_shin", "left_foot"),
        )
    else:
        sk, limbs, hips, legs = bandai.skeleton, BANDAI_LIMBS, "Hips", ("LowerLeg_L", "Foot_L")
    plain = retarget(cmu, sk, pin_feet=False)
    assert _angles(cmu, CMU_LIMBS, plain, limbs).max() < 1e-3
    res = retarget(cmu, sk)
    ang = _angles(cmu, CMU_LIMBS, res, limbs)
    assert ang[:, 4:].max() < 1e-3  # arms and head: untouched by the leg IK
    assert ang[:, :4].mean() < 3.0
    # pinning adds no pops: the feet's largest step and change of step between frames (after
    # the inserted T-pose) stay those of the plain transfer
    ft = find_feet(sk)
    pp, pr = plain.joint_positions()[1:, ft], res.joint_positions()[1:, ft]
    for k in (1, 2):
        jump_p = np.linalg.norm(np.diff(pp, k, axis=0), axis=-1).max()
        jump_r = np.linalg.norm(np.diff(pr, k, axis=0), axis=-1).max()
        assert jump_r <= 1.1 * jump_p, (k, jump_r, jump_p)
    # the body: scaled by the leg lengths, in the target's units; it faces the same way
    ratio = _leg(sk, *legs) / _leg(cmu.skeleton, "LeftLeg", "LeftFoot")
    pa = cmu.joint_positions()[:, cmu.skeleton.index("Hips")]
    pb = res.joint_positions()[:, sk.index(hips)]
    np.testing.assert_allclose(pb - pb[0], (pa - pa[0]) * ratio, atol=1e-6)  # up and across
    assert body_root(res) == sk.index(hips)  # Bandai: joint_Root stays, Hips carries the body
    side_a = _hip_vector(cmu, "LeftUpLeg", "RightUpLeg")
    side_b = _hip_vector(res, *[a for a, _ in limbs[0:3:2]])
    turn = np.degrees(np.arccos(np.clip(np.sum(side_a * side_b, -1), -1, 1)))
    assert np.median(turn) < 5.0
    # feet on the floor: over the source's contacts the lowest point of the planted foot
    # (ankle, toe joint, toe tip) rests at y = 0 (10th percentile: frames flagged planted
    # include feet landing or lifting), and it does not sink far below
    feet = find_feet(cmu.skeleton)
    c = foot_contacts(cmu, feet)
    names = guess_mapping(cmu, sk)
    feet_b = [sk.index(names[cmu.skeleton.names[j]]) for j in feet]
    pos, es = res.joint_positions(), res.end_site_positions()
    lows = []
    for k in (0, 2):  # left, right: (ankle, toe) columns
        tips = [e for e, p in enumerate(sk.end_site_parents) if p == feet_b[k + 1]]
        y = np.concatenate([pos[:, feet_b[k : k + 2], 1], es[:, tips, 1]], axis=1).min(axis=1)
        lows.append(y[c[:, k] | c[:, k + 1]])
    low = np.concatenate(lows)
    leg = _leg(sk, *legs)
    assert abs(np.percentile(low, 10)) < 0.005 * leg and 0 < np.median(low) < 0.05 * leg
    assert np.percentile(low, 1) > -0.03 * leg
    # foot sliding in body heights per second (computed here from the joint positions over
    # the source's contacts): the default keeps the source's (not worse), "fixed" cleans it
    feet_a = find_feet(cmu.skeleton)
    feet_r = [sk.index(names[cmu.skeleton.names[j]]) for j in feet_a]
    src_rel = _sliding(cmu, c, feet_a) / _height(cmu)
    res_rel = _sliding(res, c, feet_r) / _height(res)
    fixed = retarget(cmu, sk, pin_feet="fixed")
    fixed_rel = _sliding(fixed, c, feet_r) / _height(fixed)
    plain_rel = _sliding(plain, c, feet_r) / _height(plain)
    assert res_rel <= 1.02 * src_rel, (res_rel, src_rel)
    assert fixed_rel < 0.5 * src_rel and fixed_rel < 0.5 * res_rel
    print(f"sliding (heights/s): source {src_rel:.4f}, plain {plain_rel:.4f}, ", end="")
    print(f"default {res_rel:.4f}, fixed {fixed_rel:.4f}")
    rep = retarget_report(cmu, res, guess_mapping(cmu, sk))
    assert rep.result_sliding_rel <= rep.source_sliding_rel
    assert rep.mean_direction_error < 2.0 and rep.max_direction_error < 30.0
    print(f"CMU -> {which}: {rep}")


def _hip_vector(m: Motion, left: str, right: str) -> np.ndarray:
    p = m.joint_positions()
    v = p[:, m.skeleton.index(left)] - p[:, m.skeleton.index(right)]
    v[:, 1] = 0.0
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_onto_its_own_skeleton_is_the_identity():
    walk = builtin_motion("walk", 30)
    res = retarget(walk, walk.skeleton, pin_feet=False)
    dot = np.abs(np.sum(res.rotations * walk.rotations, axis=-1))
    assert np.degrees(2 * np.arccos(np.clip(dot, -1, 1))).max() < 1e-5
    d = res.root_positions - walk.root_positions
    np.testing.assert_allclose(d[:, [0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(d[:, 1], d[0, 1], atol=1e-12)  # at most a constant floor shift
    assert abs(d[0, 1]) < 0.01  # the walk's own floor is y = 0


# ---------------------------------------------------------------------------- rest poses


def _apose_skeleton(sk: Skeleton, degrees: float) -> Skeleton:
    """The built-in humanoid with its arms' offsets turned down (an A-pose rest)."""
    off = np.array(sk.offsets)
    es = [
        (n, int(p), np.array(o))
        for n, p, o in zip(sk.end_site_names, sk.end_site_parents, sk.end_site_offsets, strict=True)
    ]
    for side, sign in (("left", -1.0), ("right", 1.0)):
        a = np.radians(sign * degrees)
        m = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        for j in (f"{side}_forearm", f"{side}_hand"):
            off[sk.index(j)] = m @ off[sk.index(j)]
        es = [(n, p, m @ o if n == f"{side}_fingertip" else o) for n, p, o in es]
    return Skeleton(sk.names, sk.parents, off, end_sites=es, name="apose")


def test_tpose_source_onto_apose_targets():
    wave = builtin_motion("wave", 30)
    sk = humanoid_skeleton()
    arms = HUMANOID_LIMBS[4:8]
    # (a) the rest pose given as a posture with the arms turned down 40 degrees
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (len(sk), 1))
    rot[sk.index("left_upper_arm")] = quat_from_axis_angle([0, 0, 1], np.radians(-40))
    rot[sk.index("right_upper_arm")] = quat_from_axis_angle([0, 0, 1], np.radians(40))
    apose = Posture(sk, rot, sk.offsets[0])
    res = retarget(wave, apose, pin_feet=False)
    assert _angles(wave, arms, res, arms).max() < 1e-3
    # (b) a skeleton whose own rest (identity rotations) is an A-pose
    ska = _apose_skeleton(sk, 40.0)
    res = retarget(wave, ska)
    assert _angles(wave, arms, res, arms).max() < 1e-3
    # without the rest correction the arms would be 40 degrees off: the check can fail
    naive = Motion(ska, wave.rotations, wave.root_positions, wave.frame_time)
    assert _angles(wave, arms, naive, arms).max() > 35.0
    # and back: an A-pose source onto the T-pose skeleton
    back = retarget(res, sk)
    assert _angles(wave, arms, back, arms).max() < 1e-3


# ---------------------------------------------------------------------------- bad input


def test_bad_input(shared_data, cmu):
    sk = humanoid_skeleton()
    sinus = load(shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh")
    with pytest.raises(MotionError, match="mapping: no joints"):
        retarget(sinus, sk)
    with pytest.raises(MotionError, match="mapping: no joints"):
        retarget(cmu, sk, mapping={})
    with pytest.raises(MotionError, match="'Hipz'"):
        retarget(cmu, sk, mapping={"Hipz": "pelvis"})
    with pytest.raises(MotionError, match="target joint 'hips'"):
        retarget(cmu, sk, mapping={"Hips": "hips"})
    with pytest.raises(MotionError, match="mapped twice"):
        retarget(cmu, sk, mapping={"Hips": "pelvis", "LowerBack": "pelvis"})
    with pytest.raises(MotionError, match="target:"):
        retarget(cmu, "humanoid")
    with pytest.raises(MotionError, match="motion:"):
        retarget(sk, sk)
    with pytest.raises(MotionError, match="src:"):
        guess_mapping(3, sk)
    walk = builtin_motion("walk", 30)
    root = np.array(walk.root_positions)
    root[5, 1] = np.nan  # a motion made without the constructor's checks
    bad = Motion._from_owned(walk.skeleton, np.array(walk.rotations), root, walk.frame_time)
    with pytest.raises(MotionError, match=r"motion\.root_positions"):
        retarget(bad, sk)
    with pytest.raises(MotionError, match="frames"):
        retarget_report(walk, walk[:10])


# ---------------------------------------------------------------------------- command line


def test_cli_retarget(shared_data, tmp_path, capsys):
    out = tmp_path / "on_builtin.bvh"
    src = str(shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh")
    assert main(["retarget", src, "--to", "builtin", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "bone directions: mean" in text and "foot sliding: source" in text
    back = load(out)
    assert back.skeleton.names == humanoid_skeleton().names and back.num_frames == 344
    out2 = tmp_path / "on_bandai.glb"
    args = ["retarget", src, "--to", str(shared_data / BANDAI), "-o", str(out2)]
    assert main([*args, "--map", "LowerBack=Spine"]) == 0
    glb = load(out2)
    assert glb.skeleton.names[0] == "joint_Root"
    assert glb.motions[0].duration == pytest.approx(343 * 0.0083333, abs=1e-3)
    capsys.readouterr()
    assert main(["retarget", src, "--to", "builtin", "-o", str(out), "--map", "Nope=pelvis"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'Nope'" in err and "Traceback" not in err
    # a Z-up file in decimetres: --up and --scale convert the input first; the result stands
    zombie = str(shared_data / "bvh/makehuman/zombieWalk1.bvh")
    args = ["retarget", zombie, "--up", "z", "--scale", "0.1", "--to", "builtin", "-o", str(out)]
    assert main(args) == 0
    up = load(out).joint_positions()
    sk = humanoid_skeleton()
    assert np.all(up[:, sk.index("head"), 1] > up[:, sk.index("pelvis"), 1] + 0.3)
    assert main(["retarget", str(tmp_path / "missing.bvh"), "--to", "builtin", "-o", str(out)]) == 2
    assert main(["retarget", src, "--to", "builtin", "-o", str(tmp_path / "x.txt")]) == 2


# ---------------------------------------------------------------------------- up axes

ZOMBIE = "bvh/makehuman/zombieWalk1.bvh"  # MakeHuman: Z-up, decimetres
TO_Y = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Z-up -> Y-up: (x, y, z) -> (x, z, -y)


def _z_up_humanoid() -> Skeleton:
    """The built-in humanoid with its offsets turned Z-up (head along +Z)."""
    return humanoid_skeleton().transformed(TO_Y.T)


def test_z_up_source_stands_on_the_humanoid(shared_data):
    zombie = load(shared_data / ZOMBIE)
    sk = humanoid_skeleton()
    with pytest.warns(AnimkitWarning, match="Z-up"):
        res = retarget(zombie, sk)
    pos = res.joint_positions()
    head, pelvis = pos[:, sk.index("head")], pos[:, sk.index("pelvis")]
    # upright: head above the pelvis along +Y by most of the trunk's rest length
    trunk = np.linalg.norm(sk.rest_positions()[sk.index("head")] - sk.rest_positions()[0])
    assert np.all(head[:, 1] - pelvis[:, 1] > 0.8 * trunk)
    rep = retarget_report(zombie, res)
    assert rep.mean_direction_error < 2.0
    # the self-check compares in a common frame: the result laid down (head along +Z) fails
    lie = quat_from_axis_angle([1.0, 0.0, 0.0], np.pi / 2)  # +Y -> +Z
    rot = np.array(res.rotations)
    rot[:, 0] = quat_mul(lie, rot[:, 0])
    lying = res.replace(rotations=rot, root_positions=np.array(res.root_positions) @ TO_Y)
    lp = lying.joint_positions()
    assert np.all(lp[:, sk.index("head"), 2] - lp[:, sk.index("pelvis"), 2] > 0.8 * trunk)
    assert retarget_report(zombie, lying).mean_direction_error > 45.0


def test_z_up_target_gets_a_z_up_result(shared_data, cmu, bandai):
    # a rest pose that is no standing body (Bandai's bones all lie along X) is not turned
    with warnings.catch_warnings():
        warnings.simplefilter("error", AnimkitWarning)
        retarget(cmu, bandai.skeleton, pin_feet=False)
    zombie = load(shared_data / ZOMBIE)
    skz = _z_up_humanoid()
    for src, up in ((cmu, "y"), (zombie, "z")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res_y = retarget(src, humanoid_skeleton())
            res_z = retarget(src, skz)
        assert any("target" in str(w.message) and "Z-up" in str(w.message) for w in caught)
        assert res_z.skeleton is skz
        # the Z-up result is the Y-up one turned by the fixed matrix (positions p -> TO_Y.T p)
        pz, py = res_z.joint_positions(), res_y.joint_positions()
        np.testing.assert_allclose(pz, py @ TO_Y, atol=1e-9 * skz.height())
        head, pelvis = pz[:, skz.index("head")], pz[:, skz.index("pelvis")]
        assert np.all(head[:, 2] - pelvis[:, 2] > 0.25 * skz.height()), up
        assert retarget_report(src, res_z).mean_direction_error < 2.0


# ---------------------------------------------------------------------------- core roles


def test_mapping_needs_a_biped(shared_data, cmu):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnimkitWarning)
        fox = load(shared_data / "gltf/khronos_via_bevy/Fox.glb")
    with pytest.raises(MotionError, match=r"target has no thigh_l.*foot_r"):
        retarget(cmu, fox)
    sk = humanoid_skeleton()
    legless = {k: v for k, v in guess_mapping(cmu, sk).items() if "Left" not in k}
    with pytest.raises(MotionError, match=r"source joints not mapped: thigh_l \('LeftUpLeg'\)"):
        retarget(cmu, sk, mapping=legless)
    with pytest.raises(MotionError, match="pin_feet"):
        retarget(cmu, sk, pin_feet="clean")


def test_cli_retarget_axes_and_pinning(shared_data, tmp_path, capsys):
    out = tmp_path / "z.bvh"
    zombie = str(shared_data / ZOMBIE)
    # no --up: the Z-up body is detected, said, and the result stands
    assert main(["retarget", zombie, "--to", "builtin", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "Z-up" in err
    sk = humanoid_skeleton()
    pos = load(out).joint_positions()
    assert np.all(pos[:, sk.index("head"), 1] > pos[:, sk.index("pelvis"), 1] + 0.3)
    src = str(shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh")
    assert main(["retarget", src, "--to", "builtin", "-o", str(out), "--pin", "fixed"]) == 0
    capsys.readouterr()
    assert main(["retarget", src, "--to", "builtin", "-o", str(out), "--map", "Hips"]) == 2
    assert "SOURCE_JOINT=TARGET_JOINT" in capsys.readouterr().err
