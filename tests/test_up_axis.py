"""Up-axis detection on every shared file (the MANIFEST states each file's up axis), on the
built-in data, and on the same bodies turned to every other axis (the turn is the oracle)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import animkit
from animkit import AnimkitWarning, Motion
from animkit.up_axis import detect_up
from conftest import BVH_FILES

#: up axis per shared file, as MANIFEST.md states it ("n/a" files must give None)
EXPECTED = {
    "bvh/bandai_namco/dataset-1_dash_normal_001.bvh": "y",
    "bvh/bandai_namco/dataset-1_kick_normal_001.bvh": "y",
    "bvh/bandai_namco/dataset-1_run_normal_001.bvh": "y",
    "bvh/bandai_namco/dataset-1_walk_normal_002.bvh": "y",
    "bvh/bandai_namco/dataset-2_run_normal_001.bvh": "y",
    "bvh/bandai_namco/dataset-2_wave-left-hand_active_011.bvh": "y",
    "bvh/bvh-toolbox/walk01.bvh": "y",
    "bvh/cmu_cgspeed_delfem2/jump.bvh": "y",
    "bvh/cmu_cgspeed_delfem2/walk.bvh": "y",
    "bvh/cmu_cgspeed_fairmotion/01_01.bvh": "y",
    "bvh/fairmotion_synthetic/pfnn_hierarchy.bvh": "y",
    "bvh/fairmotion_synthetic/sinusoidal.bvh": None,
    "bvh/fairmotion_synthetic/sinusoidal_2.bvh": None,
    "bvh/lafan1_resolved/Geno_bind.bvh": "y",
    "bvh/lafan1_resolved/Geno_stance.bvh": "y",
    "bvh/makehuman/dance1.bvh": "z",
    "bvh/makehuman/tpose.bvh": "z",
    "bvh/makehuman/walk1.bvh": "z",
    "bvh/makehuman/zombieWalk1.bvh": "z",
    "bvh/mixamo_via_bvh-python/test_freebvh.bvh": "y",
    "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh": "y",
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh": "y",
    "asf_amc/cmu/01_01.amc": "y",
    "asf_amc/cmu/11_01.amc": "y",
    "asf_amc/cmu/01.asf": "y",  # the skeleton alone: its rest pose
    "asf_amc/cmu/11.asf": "y",
    "gltf/delfem2/rig_transfer_from_bvh.glb": "y",
    "gltf/khronos_via_bevy/Fox.glb": "y",
    "gltf/khronos_via_delfem2/CesiumMan.glb": "y",  # authored Z-up, a parent node turns it
    "gltf/khronos_via_delfem2/RiggedFigure.glb": "y",
    # not bodies: a 2-joint strip and a 2-joint cylinder have no up to tell
    "gltf/khronos_via_bevy/SimpleSkin.gltf": None,
    "gltf/khronos_via_delfem2/RiggedSimple.glb": None,
}

BUILTIN = ["builtin:walk", "builtin:run", "builtin:idle", "builtin:wave", "builtin:jump"]


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnimkitWarning)
        return animkit.load(path)


def test_every_shared_bvh_is_listed():
    assert set(BVH_FILES) <= set(EXPECTED)


@pytest.mark.parametrize("rel", list(EXPECTED))
def test_shared_files(shared_data, rel):
    assert detect_up(_load(shared_data / rel)) == EXPECTED[rel]


def test_locomotion_corpus_is_y_up(shared_data):
    """The 32-clip Bandai Namco locomotion corpus (MANIFEST: +Y, cm)."""
    files = sorted((shared_data / "bvh/bandai_namco/locomotion").glob("*.bvh"))
    assert len(files) == 32
    assert {f.name: detect_up(_load(f)) for f in files} == {f.name: "y" for f in files}


@pytest.mark.parametrize("name", [*BUILTIN, "builtin:character"])
def test_builtin_data_is_y_up(name):
    assert detect_up(_load(name)) == "y"


def _turned(motion: Motion, rot: Rotation) -> Motion:
    """``motion`` with the whole body turned by ``rot`` about the origin (root joint only)."""
    q = rot.as_quat()[[3, 0, 1, 2]]  # scipy x, y, z, w -> w, x, y, z
    root_q = motion.rotations[:, 0]
    w1, v1 = q[0], q[1:]
    w2, v2 = root_q[:, :1], root_q[:, 1:]
    turned = np.concatenate(
        [w1 * w2 - v2 @ v1[:, None], w1 * v2 + w2 * v1 + np.cross(v1, v2)], axis=1
    )
    rots = motion.rotations.copy()
    rots[:, 0] = turned
    return Motion(
        motion.skeleton,
        rots,
        rot.apply(np.array(motion.root_positions)),
        motion.frame_time,
        translations=motion.translations,
        scales=motion.scales,
        name=motion.name,
    )


#: scipy rotations taking +Y to each signed axis
TURNS = {
    "y": Rotation.identity(),
    "-y": Rotation.from_euler("x", 180, degrees=True),
    "z": Rotation.from_euler("x", 90, degrees=True),
    "-z": Rotation.from_euler("x", -90, degrees=True),
    "x": Rotation.from_euler("z", -90, degrees=True),
    "-x": Rotation.from_euler("z", 90, degrees=True),
}


def _label(v) -> str:
    k = int(np.argmax(np.abs(v)))
    return ("-" if v[k] < 0 else "") + "xyz"[k]


@pytest.mark.parametrize("axis", list(TURNS))
@pytest.mark.parametrize(
    "rel", [r for r in EXPECTED if not r.endswith((".asf", "rig_transfer_from_bvh.glb"))]
)
def test_turned_bodies_follow_the_turn(shared_data, rel, axis):
    """Every shared motion turned six ways: the answer turns with it (the turn is the
    oracle), and a file with no clear up stays unclear."""
    rot = TURNS[axis]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnimkitWarning)
        motion = animkit.load_motion(shared_data / rel)
    want = EXPECTED[rel]
    if want is not None:
        vec = np.eye(3)["xyz".index(want[-1])] * (-1 if want.startswith("-") else 1)
        want = _label(rot.apply(vec))
    assert detect_up(_turned(motion, rot)) == want


def test_builtin_walk_turned_to_z(shared_data):
    m = _load("builtin:walk")
    assert detect_up(_turned(m, TURNS["z"])) == "z"
    assert detect_up(_turned(m, TURNS["-x"])) == "-x"


def test_a_body_lying_diagonally_is_unclear(shared_data):
    """Head-to-feet at 45 degrees between two axes: no axis is claimed."""
    m = _load(shared_data / "bvh/lafan1_resolved/Geno_stance.bvh")
    assert detect_up(_turned(m, Rotation.from_euler("x", 45, degrees=True))) is None


def test_accepts_postures_characters_and_keyframe_clips(shared_data):
    char = _load(shared_data / "gltf/khronos_via_delfem2/CesiumMan.glb")
    assert detect_up(char) == "y"
    assert detect_up(char.motions[0]) == "y"
    assert detect_up(char.rest_posture) == "y"
    m = _load(shared_data / "bvh/makehuman/walk1.bvh")
    assert detect_up(m.posture(0)) == "z"


@pytest.mark.parametrize("up", ["x", "z", "-x", "-y", "-z"])
def test_every_detected_axis_converts_upright(tmp_path, up):
    # the advice `--up AXIS` that info gives must stand the body up (signed axes included)
    from animkit import editing
    from animkit.info import describe_motion

    walk = animkit.load("builtin:walk")
    to_file = editing.up_axis_matrix(up).T  # the file's axes: its `up` is animkit's +Y
    f = editing.transform(walk, to_file)
    assert detect_up(f) == up
    assert f"--up {up}" in describe_motion(f, "walk.bvh", "bvh").text()
    back = editing.convert(f, up=up)
    assert detect_up(back) == "y"
    assert np.allclose(back.joint_positions(), walk.joint_positions(), atol=1e-9)
