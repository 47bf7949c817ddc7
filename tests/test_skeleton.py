"""The skeleton model: segments and joints kept apart, immutability, compiled arrays."""

from __future__ import annotations

import numpy as np
import pytest

from animkit import Skeleton, SkeletonError
from animkit.data import humanoid_skeleton


def small():
    return Skeleton(
        ["root", "a", "b", "c"],
        [-1, 0, 1, 0],
        [[0, 1, 0], [1, 0, 0], [0, 2, 0], [-1, 0, 0]],
        end_sites=[("tip", 2, [0, 1, 0])],
        name="small",
    )


def test_segments_and_joints_are_separate():
    sk = small()
    seg_a = sk.segment("a")
    assert seg_a.joints == (1, 2)  # its root-side joint, then the joint to child b
    assert np.allclose(seg_a.joint_positions, [[0, 0, 0], [0, 2, 0]])  # in a's frame
    j_b = sk.joint("b")
    assert j_b.segments == (1, 2)  # links segment a (root side) and segment b (tip side)
    assert sk.joint("root").segments == (-1, 0) and sk.joint("root").is_root
    assert sk.segment("b").end_sites[0].name == "tip"
    assert sk.segment("root").children == (1, 3)


def test_compiled_arrays_are_read_only():
    sk = small()
    for arr in (sk.parents, sk.offsets, sk.end_site_offsets, sk.end_site_parents):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        sk.foo = 1
    assert list(sk.parents) == [-1, 0, 1, 0]


def test_validation():
    with pytest.raises(SkeletonError, match="parents must come before"):
        Skeleton(["a", "b"], [-1, 1], np.zeros((2, 3)))
    with pytest.raises(SkeletonError, match="duplicate"):
        Skeleton(["a", "a"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(SkeletonError, match="offsets"):
        Skeleton(["a", "b"], [-1, 0], np.zeros((3, 3)))
    with pytest.raises(SkeletonError, match="finite"):
        Skeleton(["a"], [-1], [[np.nan, 0, 0]])
    with pytest.raises(SkeletonError, match="no joint named"):
        small().index("zzz")


def test_queries():
    sk = small()
    assert sk.chain("b") == (0, 1, 2)
    assert sk.chain("b", base="a") == (1, 2)
    assert sk.descendants("root") == (1, 2, 3)
    assert np.allclose(sk.rest_positions(), [[0, 1, 0], [1, 1, 0], [1, 3, 0], [-1, 1, 0]])
    assert np.allclose(sk.rest_end_site_positions(), [[1, 4, 0]])
    assert sk.height() == pytest.approx(3.0)
    assert np.allclose(sk.scaled(2).offsets, 2 * sk.offsets)
    assert sk.renamed({"a": "A"}).names == ("root", "A", "b", "c")


def test_mirror_indices_from_names():
    sk = humanoid_skeleton()
    m = sk.mirror_indices()
    assert sk.names[m[sk.index("left_thigh")]] == "right_thigh"
    assert m[sk.index("spine")] == sk.index("spine")
    assert np.array_equal(m[m], np.arange(len(sk)))
    cmu = Skeleton(
        [
            "Hips",
            "LHipJoint",
            "RHipJoint",
            "LeftUpLeg",
            "RightUpLeg",
            "mixamorig:LeftArm",
            "mixamorig:RightArm",
            "Hand_L",
            "Hand_R",
        ],
        [-1, 0, 0, 1, 2, 0, 0, 0, 0],
        np.zeros((9, 3)),
    )
    pairs = {cmu.names[i]: cmu.names[j] for i, j in enumerate(cmu.mirror_indices())}
    assert pairs["LHipJoint"] == "RHipJoint" and pairs["LeftUpLeg"] == "RightUpLeg"
    assert pairs["mixamorig:LeftArm"] == "mixamorig:RightArm" and pairs["Hand_L"] == "Hand_R"


def test_builtin_humanoid():
    sk = humanoid_skeleton()
    assert 18 <= len(sk) <= 24
    assert sk.joint("left_shin").dof == "hinge" and sk.joint("left_forearm").dof == "hinge"
    assert sk.joint("left_shin").limits is not None
    assert 1.6 < sk.height() < 1.8
    off = sk.offsets
    m = sk.mirror_indices()
    assert np.allclose(off[m] * [-1, 1, 1], off)  # left/right symmetric


def test_builtin_limits_follow_the_rotation_order():
    # regression: the humanoid's ball-joint limits were written about X, Y, Z but the skeleton
    # reads them in each joint's rotation order (ZXY), so a thigh allowed -120 deg sideways
    from animkit import rotations as R
    from animkit.data import humanoid_skeleton

    sk = humanoid_skeleton()
    thigh = sk.joint("left_thigh")
    assert thigh.rotation_order == "ZXY"
    z, x, _ = np.rad2deg(thigh.limits)
    assert np.allclose(x, (-120, 30))  # flexion forward is a negative turn about X
    assert np.allclose(z, (-30, 45))  # abduction of the left leg: positive about Z
    # a 100-degree forward flexion is inside the limits, a 100-degree sideways swing is not
    q_flex = R.quat_from_axis_angle([1, 0, 0], np.deg2rad(-100))
    ang = np.rad2deg(R.quat_to_euler(q_flex, "ZXY", near=np.zeros(3)))
    assert np.all(
        (ang >= np.rad2deg(thigh.limits[:, 0]) - 1e-9)
        & (ang <= np.rad2deg(thigh.limits[:, 1]) + 1e-9)
    )
    q_side = R.quat_from_axis_angle([0, 0, 1], np.deg2rad(-100))
    ang = np.rad2deg(R.quat_to_euler(q_side, "ZXY", near=np.zeros(3)))
    assert not np.all(
        (ang >= np.rad2deg(thigh.limits[:, 0])) & (ang <= np.rad2deg(thigh.limits[:, 1]))
    )
