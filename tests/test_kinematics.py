"""Forward kinematics: batched kernel against the recursive reference and a numpy version."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import animkit
from animkit import Posture, kinematics
from animkit import rotations as R
from animkit.data import humanoid_skeleton, load_default


def numpy_fk(skeleton, rot, root, trans=None):
    """Plain numpy FK: a loop over joints, vectorised over frames."""
    mats = R.quat_to_matrix(rot)
    f, j = rot.shape[:2]
    wr = np.zeros((f, j, 3, 3))
    wp = np.zeros((f, j, 3))
    for i in range(j):
        t = root if i == 0 else (trans[:, i] if trans is not None else skeleton.offsets[i])
        p = skeleton.parents[i]
        if p < 0:
            wr[:, i] = mats[:, i]
            wp[:, i] = t
        else:
            wr[:, i] = wr[:, p] @ mats[:, i]
            wp[:, i] = wp[:, p] + np.einsum("fij,fj->fi", wr[:, p], np.broadcast_to(t, (f, 3)))
    return wr, wp


@pytest.fixture(scope="module")
def walk():
    return load_default().motion("walk", fps=60)


def test_batched_matches_recursive_reference(walk):
    frames = walk.forward_kinematics()
    for f in (0, 17, len(walk) - 1):
        ref = kinematics.forward_kinematics_recursive(walk.posture(f))
        assert np.allclose(frames.rotations[f], ref.rotations, atol=1e-12)
        assert np.allclose(frames.positions[f], ref.positions, atol=1e-12)
    assert np.allclose(walk.joint_positions(), frames.positions, atol=1e-12)


def test_batched_matches_numpy(walk):
    wr, wp = numpy_fk(walk.skeleton, walk.rotations, walk.root_positions)
    frames = walk.forward_kinematics()
    assert np.allclose(frames.rotations, wr, atol=1e-12)
    assert np.allclose(frames.positions, wp, atol=1e-12)


def test_translations_and_multiple_roots(shared_data):
    m = animkit.load(shared_data / "bvh/bandai_namco/dataset-1_dash_normal_001.bvh")
    assert m.translations is not None
    _, wp = numpy_fk(m.skeleton, m.rotations, m.root_positions, m.translations)
    assert np.allclose(m.joint_positions(), wp, atol=1e-9)
    ref = kinematics.forward_kinematics_recursive(m.posture(5))
    assert np.allclose(ref.positions, wp[5], atol=1e-9)


def test_leading_dimensions_broadcast(walk):
    sk = walk.skeleton
    rot = walk.rotations[:12].reshape(3, 4, len(sk), 4)
    root = walk.root_positions[:12].reshape(3, 4, 3)
    pos = kinematics.joint_positions_arrays(sk, rot, root)
    assert pos.shape == (3, 4, len(sk), 3)
    assert np.allclose(pos.reshape(12, len(sk), 3), walk.joint_positions()[:12])
    frames = kinematics.forward_kinematics_arrays(sk, rot, root)
    assert frames.rotations.shape == (3, 4, len(sk), 3, 3)
    # a single posture: (J, 4) and (3,)
    one = kinematics.joint_positions_arrays(sk, walk.rotations[0], walk.root_positions[0])
    assert one.shape == (len(sk), 3)


def test_segment_frames_helpers(walk):
    frames = walk.forward_kinematics()
    m = frames.matrices
    assert m.shape == (len(walk), len(walk.skeleton), 4, 4)
    assert np.allclose(m[..., 3, 3], 1.0)
    q = frames.quaternions
    assert np.allclose(R.quat_to_matrix(q), frames.rotations, atol=1e-12)
    es = walk.end_site_positions()
    sk = walk.skeleton
    manual = frames.positions[:, sk.end_site_parents] + np.einsum(
        "feij,ej->fei", frames.rotations[:, sk.end_site_parents], sk.end_site_offsets
    )
    assert np.allclose(es, manual)


def test_velocities(walk):
    v = walk.joint_velocities()
    p = walk.joint_positions()
    assert v.shape == p.shape
    assert np.allclose(v[1:-1], (p[2:] - p[:-2]) / (2 * walk.frame_time))
    # the walk moves forward at about 1.2 m/s
    assert 1.0 < v[:, 0, 2].mean() < 1.4
    w = kinematics.angular_velocities(walk.rotations, walk.frame_time)
    assert w.shape == (len(walk), len(walk.skeleton), 3)
    # constant rotation speed about Z recovers the rate
    q = R.quat_from_axis_angle([0, 0, 1], np.linspace(0, 1, 11))
    assert np.allclose(kinematics.angular_velocities(q, 0.1), [0, 0, 1.0])


def test_shape_errors(walk):
    sk = walk.skeleton
    with pytest.raises(animkit.MotionError):
        kinematics.joint_positions_arrays(sk, np.zeros((5, 3, 4)), np.zeros((5, 3)))
    with pytest.raises(animkit.MotionError):
        kinematics.joint_positions_arrays(sk, walk.rotations, np.zeros((2, 3)))


def test_posture_api(walk):
    p = walk.posture(3)
    assert isinstance(p, Posture)
    assert np.allclose(p.joint_positions(), walk.joint_positions()[3])
    assert np.allclose(p.root_orientation, walk.rotations[3, 0])
    rest = Posture.rest(walk.skeleton)
    assert np.allclose(rest.joint_positions(), walk.skeleton.rest_positions())
    fr = animkit.forward_kinematics(walk)
    assert isinstance(fr, kinematics.SegmentFrames)
    # the rest pose's joints sit at the summed offsets of their ancestors (brute force)
    sk = walk.skeleton
    summed = np.zeros((len(sk), 3))
    for j in range(len(sk)):
        k = j
        while k >= 0:
            summed[j] += sk.offsets[k]
            k = sk.parents[k]
    assert np.allclose(rest.joint_positions(), summed)


def test_fk_into_caller_buffers_and_subtree_restart(shared_data):
    from animkit.kinematics import (
        forward_kinematics_arrays,
        forward_kinematics_into,
        forward_kinematics_recursive,
        frames_buffer,
    )

    m = animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")[::50]
    sk = m.skeleton
    out = frames_buffer(sk, (len(m),))
    got = forward_kinematics_into(sk, m.rotations, m.root_positions, out=out)
    assert got is out
    full = forward_kinematics_arrays(sk, m.rotations, m.root_positions)
    assert np.array_equal(out.positions, full.positions)
    # change the rotations of one arm, restart FK from the shoulder only
    arm = sk.index("LeftArm")
    rng = np.random.default_rng(5)
    rot = np.array(m.rotations)
    for j in (arm, *sk.descendants(arm)):
        rot[:, j] = R.quat_normalize(rng.normal(size=(len(m), 4)))
    before = np.array(out.positions)
    forward_kinematics_into(sk, rot, m.root_positions, out=out, start="LeftArm")
    ref = forward_kinematics_recursive(animkit.Posture(sk, rot[3], m.root_positions[3]))
    assert np.allclose(out.positions[3], ref.positions, atol=1e-9)
    assert np.allclose(out.rotations[3], ref.rotations, atol=1e-12)
    outside = np.setdiff1d(np.arange(len(sk)), (arm, *sk.descendants(arm)))
    assert np.array_equal(out.positions[:, outside], before[:, outside])
    with pytest.raises(animkit.MotionError, match=r"out\.positions"):
        bad = animkit.SegmentFrames(out.rotations, np.empty((len(m), len(sk), 3), np.float32))
        forward_kinematics_into(sk, rot, m.root_positions, out=bad)


def test_local_rotations_inverts_world_rotations():
    from animkit.kinematics import forward_kinematics_arrays, local_rotations, world_rotations

    sk = humanoid_skeleton()
    rng = np.random.default_rng(6)
    q = R.quat_normalize(rng.normal(size=(7, len(sk), 4)))
    w = world_rotations(sk, q)
    # oracle: the rotation part of FK (matrices), compared through scipy
    mats = forward_kinematics_arrays(sk, q, np.zeros((7, 3))).rotations
    ref = Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    assert np.allclose(np.abs(np.sum(w.reshape(-1, 4) * ref, -1)), 1, atol=1e-9)
    back = local_rotations(sk, w)
    assert np.allclose(np.abs(np.sum(back * q, -1)), 1, atol=1e-9)
