"""Facing, trajectories, the body's root joint and real bones (trajectory.py, body.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import animkit
from animkit import Motion, body, trajectory
from animkit import rotations as R
from animkit.data import humanoid_skeleton, load_default


@pytest.fixture(scope="module")
def walk():
    return load_default().motion("walk", fps=30)


def test_root_trajectory_and_facing(walk):
    traj = trajectory.root_trajectory(walk)
    assert np.allclose(traj[:, 1], 0)
    assert traj[-1, 2] > 2.0  # walks forward along +Z
    face = trajectory.facing_directions(walk)
    assert np.allclose(np.linalg.norm(face, axis=-1), 1)
    assert np.all(face[:, 2] > 0.98)
    turn = R.quat_from_axis_angle([0, 1, 0], np.pi / 2)
    rot = np.array(walk.rotations)
    rot[:, 0] = R.quat_mul(turn, rot[:, 0])
    turned = walk.replace(rotations=rot)
    assert np.all(trajectory.facing_directions(turned)[:, 0] > 0.98)
    yaw = trajectory.facing_rotations(turned)
    assert np.allclose(R.quat_apply(yaw, [0, 0, 1]), trajectory.facing_directions(turned))


def test_facing_of_an_exact_half_turn_is_a_yaw_not_a_roll():
    # regression: quat_between(f0, -f0) picked a half-turn about any perpendicular axis, so
    # an exact 180-degree turn of a character facing +X came out as a roll
    sk = humanoid_skeleton()
    turn_x = R.quat_to_matrix(R.quat_from_axis_angle([0, 1, 0], np.pi / 2))
    sk = sk.transformed(turn_x)  # this skeleton faces +X at rest
    yaws = np.deg2rad([0.0, 90.0, 180.0, 270.0, 360.0])
    rot = np.broadcast_to(R.quat_identity(len(sk)), (len(yaws), len(sk), 4)).copy()
    rot[:, 0] = R.quat_from_axis_angle([0, 1, 0], yaws)
    m = Motion(sk, rot, np.zeros((len(yaws), 3)), 1 / 30)
    q = trajectory.facing_rotations(m)
    assert np.allclose(q[:, [1, 3]], 0.0, atol=1e-12)  # rotations about +Y only
    # scipy as the oracle of where the character's rest facing (+X) ends up
    ref = Rotation.from_quat(np.asarray(rot[:, 0])[:, [1, 2, 3, 0]]).apply([1, 0, 0])
    assert np.allclose(trajectory.facing_directions(m), ref, atol=1e-9)
    assert np.allclose(R.quat_apply(q, [0, 0, 1]), ref, atol=1e-9)  # heading from +Z
    assert np.allclose(np.diff(trajectory.facing_angles(m)), np.deg2rad(90), atol=1e-9)


def test_body_root_and_bones_of_a_file_with_a_ground_root(shared_data):
    m = animkit.load(shared_data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh")
    b = body.body_root(m)
    assert m.skeleton.names[b] == "Hips"
    links = body.bone_links(m)
    assert (0, b) not in {tuple(x) for x in links}  # joint_Root -> Hips is no bone
    assert len(links) == len(m.skeleton) - 2
    # every drawn bone keeps its length in every frame (an independent check of "rigid")
    p = m.joint_positions()
    lengths = np.linalg.norm(p[:, links[:, 1]] - p[:, links[:, 0]], axis=-1)
    assert np.ptp(lengths, axis=0).max() < 1e-6 * m.skeleton.height()
    # the facing follows the body: the Bandai walk heads in a consistent direction
    traj = trajectory.root_trajectory(m)
    heading = traj[-1] - traj[0]
    face = trajectory.facing_directions(m).mean(axis=0)
    assert np.dot(heading / np.linalg.norm(heading), face / np.linalg.norm(face)) > 0.9


def test_body_root_of_an_ordinary_skeleton(walk, shared_data):
    assert body.body_root(walk) == 0
    assert len(body.bone_links(walk)) == len(walk.skeleton) - 1
    cmu = animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    assert body.body_root(cmu) == 0
