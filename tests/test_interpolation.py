"""Posture interpolation, Karcher blending and keyframe reduction (oracles: scipy, brute force)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import animkit
from animkit import Motion, MotionError, Posture
from animkit.data import humanoid_skeleton
from animkit.interpolation import blend, blend_rotations, interpolate, reduce_keyframes


def _wxyz(r: Rotation) -> np.ndarray:
    q = r.as_quat()
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _rot(q: np.ndarray) -> Rotation:
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def _angle(a, b):
    return (_rot(a).inv() * _rot(b)).magnitude()


def _random_posture(sk, rng, spread=1.0):
    q = _wxyz(Rotation.from_rotvec(rng.normal(size=(len(sk), 3)) * spread))
    return Posture(sk, q, rng.normal(size=3))


@pytest.fixture(scope="module")
def sk():
    return humanoid_skeleton()


def test_interpolate_postures_is_scipy_slerp_on_the_shortest_arc(sk):
    rng = np.random.default_rng(3)
    a, b = _random_posture(sk, rng, 1.5), _random_posture(sk, rng, 1.5)
    flipped = Posture(sk, -b.rotations, b.root_position)  # same rotations, other signs
    for w in (0.0, 0.25, 0.7, 1.0):
        p = interpolate(a, b, w)
        pf = interpolate(a, flipped, w)
        for j in range(len(sk)):
            ref = Slerp([0, 1], _rot(np.stack([a.rotations[j], b.rotations[j]])))(w)
            assert _angle(p.rotations[j], _wxyz(ref)) < 1e-9
            assert _angle(pf.rotations[j], _wxyz(ref)) < 1e-9
        assert np.allclose(p.root_position, (1 - w) * a.root_position + w * b.root_position)


def test_interpolate_motions_per_frame_weights(sk):
    rng = np.random.default_rng(4)
    f = 12
    qa = _wxyz(Rotation.from_rotvec(rng.normal(size=(f * len(sk), 3)))).reshape(f, -1, 4)
    qb = _wxyz(Rotation.from_rotvec(rng.normal(size=(f * len(sk), 3)))).reshape(f, -1, 4)
    a = Motion(sk, qa, rng.normal(size=(f, 3)), 1 / 30)
    b = Motion(sk, qb, rng.normal(size=(f, 3)), 1 / 30)
    w = np.linspace(0, 1, f)
    m = interpolate(a, b, w)
    assert isinstance(m, Motion) and m.num_frames == f
    for i in range(f):
        for j in (0, 5):
            ref = Slerp([0, 1], _rot(np.stack([qa[i, j], qb[i, j]])))(w[i])
            assert _angle(m.rotations[i, j], _wxyz(ref)) < 1e-9
    assert np.allclose(
        m.root_positions, a.root_positions + w[:, None] * (b.root_positions - a.root_positions)
    )


def test_blend_of_two_is_slerp(sk):
    rng = np.random.default_rng(5)
    a, b = _random_posture(sk, rng, 0.8), _random_posture(sk, rng, 0.8)
    p = blend([a, b], [3.0, 1.0])  # normalised: 0.25 of b
    for j in range(len(sk)):
        ref = Slerp([0, 1], _rot(np.stack([a.rotations[j], b.rotations[j]])))(0.25)
        assert _angle(p.rotations[j], _wxyz(ref)) < 1e-9
    assert np.allclose(p.root_position, 0.75 * a.root_position + 0.25 * b.root_position)


def test_blend_is_the_karcher_mean_not_the_chordal_mean(sk):
    rng = np.random.default_rng(6)
    ps = [_random_posture(sk, rng, 0.6) for _ in range(4)]
    ps[2] = Posture(sk, -ps[2].rotations, ps[2].root_position)  # signs must not matter
    w = np.array([0.1, 0.2, 0.3, 0.4])
    m = blend(ps, w)
    worst_gap = 0.0
    for j in range(len(sk)):
        rm = _rot(m.rotations[j])
        rs = [_rot(p.rotations[j]) for p in ps]
        # the Karcher property, measured with scipy's log map
        g = sum(w[i] * (rm.inv() * rs[i]).as_rotvec() for i in range(4))
        assert np.linalg.norm(g) < 1e-10
        # brute force: scipy fixed-point iteration from scipy's chordal mean
        chordal = _rot(np.stack([p.rotations[j] for p in ps])).mean(weights=w)
        x = chordal
        for _ in range(300):
            x = x * Rotation.from_rotvec(
                sum(w[i] * (x.inv() * rs[i]).as_rotvec() for i in range(4))
            )
        assert (rm.inv() * x).magnitude() < 1e-9
        worst_gap = max(worst_gap, (rm.inv() * chordal).magnitude())
    assert worst_gap > 1e-3  # the chordal mean is a different (nearby) rotation


def test_blend_finds_the_global_mean_of_spread_rotations():
    # regression: starting from the aligned weighted sum, wide sets converged to a worse
    # critical point of the Karcher cost (found at seed 6, trial 40)
    rng = np.random.default_rng(6)
    w = np.array([0.1, 0.2, 0.3, 0.4])
    for _ in range(60):
        rs = Rotation.from_rotvec(rng.normal(size=(4, 3)) * 0.6)
        m = _rot(blend_rotations(_wxyz(rs)[None, :, None, :], w)[0, 0])
        x = rs.mean(weights=w)
        for _ in range(300):
            x = x * Rotation.from_rotvec(
                sum(w[i] * (x.inv() * rs[i]).as_rotvec() for i in range(4))
            )
        assert (m.inv() * x).magnitude() < 1e-9


def test_blend_over_stacked_frames_matches_per_frame(sk):
    rng = np.random.default_rng(7)
    f = 5
    ms = []
    for _ in range(3):
        q = _wxyz(Rotation.from_rotvec(rng.normal(size=(f * len(sk), 3)) * 0.5)).reshape(f, -1, 4)
        ms.append(Motion(sk, q, rng.normal(size=(f, 3)), 1 / 30))
    w = np.array([1.0, 2.0, 1.0])
    out = blend(ms, w)
    for i in range(f):
        p = blend([m.posture(i) for m in ms], w)
        assert np.allclose(out.rotations[i], p.rotations, atol=1e-12)
        assert np.allclose(out.root_positions[i], p.root_position)
    stacked = np.stack([m.rotations for m in ms], axis=1)  # (F, N, J, 4)
    assert np.allclose(blend_rotations(stacked, w), out.rotations, atol=1e-12)


@pytest.mark.parametrize(
    ("weights", "match"),
    [
        ([1.0, -0.5], "non-negative"),
        ([np.nan, 1.0], "finite"),
        ([0.0, 0.0], "sum to zero"),
        ([1.0, 1.0, 1.0], "expected 2 weights"),
    ],
)
def test_blend_rejects_bad_weights(sk, weights, match):
    p = Posture.rest(sk)
    with pytest.raises(MotionError, match=f"weights.*{match}|{match}"):
        blend([p, p], weights)


def test_bad_inputs_name_the_argument(sk, shared_data):
    p = Posture.rest(sk)
    other = animkit.load(shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh")
    with pytest.raises(MotionError, match=r"postures\[1\].*different skeleton"):
        blend([p, other.posture(0)], [1, 1])
    with pytest.raises(MotionError, match="different skeleton"):
        interpolate(p, other.posture(0), 0.5)
    with pytest.raises(MotionError, match="w must be"):
        interpolate(p, p, 1.5)
    with pytest.raises(MotionError, match="w must be"):
        interpolate(p, p, np.nan)


@pytest.mark.parametrize("interpolation", ["squad", "linear"])
def test_reduce_keyframes_within_tolerance(shared_data, interpolation):
    m = animkit.load(shared_data / "bvh/bandai_namco/locomotion/dataset-1_walk_happy_002.bvh")
    tol = 2.0  # cm
    km = reduce_keyframes(m, tol, interpolation)
    back = km.to_motion(m.fps)
    assert back.num_frames == m.num_frames
    err = np.linalg.norm(back.joint_positions() - m.joint_positions(), axis=-1)
    assert err.max() <= tol + 1e-9
    assert km.key_times.size < 0.7 * m.num_frames
    assert km.interpolation == interpolation
    # keys are frames of the motion, at their times
    k = np.round(km.key_times / m.frame_time).astype(int)
    assert np.allclose(km.posture_at(km.key_times[3]).rotations, m.rotations[k[3]], atol=1e-12) or (
        np.allclose(
            np.abs(np.sum(km.posture_at(km.key_times[3]).rotations * m.rotations[k[3]], -1)), 1
        )
    )


def test_reduce_keyframes_smooth_needs_fewer_keys_than_linear(shared_data):
    m = animkit.load(shared_data / "bvh/bandai_namco/locomotion/dataset-1_walk_happy_002.bvh")
    smooth = reduce_keyframes(m, 0.5, "squad")
    linear = reduce_keyframes(m, 0.5, "linear")
    assert smooth.key_times.size < linear.key_times.size
    with pytest.raises(MotionError, match="tolerance"):
        reduce_keyframes(m, 0.0)
