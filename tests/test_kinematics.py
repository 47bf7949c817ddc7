"""Forward kinematics: batched kernel against the recursive reference and a numpy version."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import Motion, Posture, kinematics
from animkit import rotations as R
from animkit.data import load_default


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
    assert isinstance(animkit.forward_kinematics(walk), kinematics.SegmentFrames)
    assert isinstance(Motion, type)
