"""Motion blending with time and root alignment, and blend spaces (oracles: the input motions
themselves under known rigid moves and time warps, brute-force DTW, geometric identities)."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import Action, Motion, MotionError
from animkit import rotations as R
from animkit.blending import (
    BlendSpace,
    blend_motions,
    dtw_path,
    gait_key_times,
    measure_parameters,
)
from animkit.body import body_root
from animkit.contacts import foot_sliding

LOCO = "bvh/bandai_namco/locomotion/"


@pytest.fixture(scope="module")
def walks(shared_data):
    names = ["dataset-2_walk_normal_001", "dataset-1_walk_happy_002"]
    return [animkit.load(shared_data / LOCO / f"{n}.bvh") for n in names]


def _moved(m: Motion, angle: float, shift) -> Motion:
    """The motion turned about +Y by ``angle`` and shifted (a rigid ground move)."""
    q = R.quat_from_axis_angle([0, 1, 0], angle)
    rot = np.array(m.rotations)
    rot[:, 0] = R.quat_mul(q, rot[:, 0])
    return m.replace(rotations=rot, root_positions=R.quat_apply(q, m.root_positions) + shift)


def _body_joints(m):
    b = body_root(m)
    return [j for j in range(len(m.skeleton)) if j >= b]


def test_one_motion_blends_to_itself(walks):
    m = walks[0]
    out = blend_motions([m], [1.0], align="none")
    assert out.num_frames == m.num_frames
    assert np.abs(out.joint_positions() - m.joint_positions()).max() < 1e-9


def test_root_alignment_blends_a_moved_copy_to_the_original(walks):
    m = walks[0]
    copy = _moved(m, 2.0, [300.0, 0.0, -150.0])  # elsewhere, facing elsewhere
    out = blend_motions([m, copy], [0.5, 0.5], align="none")
    j = _body_joints(m)
    err = np.abs(out.joint_positions()[:, j] - m.joint_positions()[:, j]).max()
    assert err < 1e-6
    # without alignment a plain per-frame blend lands halfway between the two
    naive = animkit.interpolation.blend([m, copy], [0.5, 0.5])
    assert np.abs(naive.joint_positions()[:, j] - m.joint_positions()[:, j]).max() > 50


def test_key_time_alignment_undoes_a_time_warp(walks):
    m = walks[0][:121]
    slow = m.replace(frame_time=m.frame_time * 1.5)  # the same poses, 1.5x slower
    keys = [np.array([0.0, m.duration]), np.array([0.0, slow.duration])]
    out = blend_motions([m, slow], [0.5, 0.5], key_times=keys)
    assert out.duration == pytest.approx(1.25 * m.duration, abs=m.frame_time)
    # pose at normalised time u is the original's pose at u
    u = np.linspace(0, 1, out.num_frames)
    ref = m.sample_arrays(u * m.duration)
    ref_m = Motion(
        m.skeleton, ref.rotations, ref.root_positions, m.frame_time, translations=ref.translations
    )
    j = _body_joints(m)
    p, q = out.joint_positions()[:, j], ref_m.joint_positions()[:, j]
    # compare in the body frame of the first frame (placement follows motions[0]'s start)
    assert np.abs((p - p[:, :1]) - (q - q[:, :1])).max() < 1.0  # cm, against ~140 cm tall
    # duration follows the weights
    for w, d in (([1, 0], m.duration), ([0, 1], slow.duration), ([3, 1], 1.125 * m.duration)):
        assert blend_motions([m, slow], w, key_times=keys).duration == pytest.approx(
            d, abs=m.frame_time
        )


def test_dtw_aligns_a_time_warp(walks):
    m = walks[0][40:140]
    slow = m.resample(20)  # 1.5x fewer frames over the same duration, then played slower
    slow = slow.replace(frame_time=slow.frame_time * 1.5)
    out = blend_motions([m, slow], [0.5, 0.5], align="dtw")
    none = blend_motions([m, slow], [0.5, 0.5], align="none")
    assert out.duration == pytest.approx(1.25 * m.duration, rel=0.05)
    assert foot_sliding(out) < foot_sliding(none)


def _dtw_brute(a, b):
    n, m = len(a), len(b)
    d = np.full((n + 1, m + 1), np.inf)
    d[0, 0] = 0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = np.sum((a[i - 1] - b[j - 1]) ** 2)
            d[i, j] = c + min(d[i - 1, j], d[i, j - 1], d[i - 1, j - 1])
    return d[n, m]


def test_dtw_path_is_optimal():
    rng = np.random.default_rng(21)
    a, b = rng.normal(size=(13, 2)), rng.normal(size=(9, 2))
    i, j = dtw_path(a, b)
    assert i[0] == 0 and j[0] == 0 and i[-1] == 12 and j[-1] == 8
    assert np.all(np.diff(i) >= 0) and np.all(np.diff(j) >= 0)
    assert (
        np.all((np.diff(i) + np.diff(j)) >= 1)
        and np.all(np.diff(i) <= 1)
        and np.all(np.diff(j) <= 1)
    )
    cost = np.sum((a[i] - b[j]) ** 2)
    assert cost == pytest.approx(_dtw_brute(a, b))


def test_alignment_reduces_foot_sliding(walks):
    a, b = walks
    own = 0.5 * (foot_sliding(a) + foot_sliding(b))
    kt = foot_sliding(blend_motions([a, b], [0.5, 0.5], align="keytimes"))
    none = foot_sliding(blend_motions([a, b], [0.5, 0.5], align="none"))
    assert kt < none
    assert kt < 3.0 * own


def _cycle(m, keys):
    f0, f1 = round(keys[2] / m.frame_time), round(keys[4] / m.frame_time)
    return m[f0 : f1 + 1]


def test_blended_walk_cycle_loops_without_a_jump(walks):
    a, b = walks
    ka, kb = gait_key_times([a, b])
    ca, cb = _cycle(a, ka), _cycle(b, kb)  # left strike to left strike
    keys = [np.linspace(0, c.duration, 5) for c in (ca, cb)]
    out = blend_motions([ca, cb], [0.4, 0.6], key_times=keys)
    j = _body_joints(out)

    def steps(m):
        act = Action(m)
        ft = m.frame_time
        ts = np.arange(-3, 4) * ft + m.duration  # across the seam into cycle 1
        p = np.stack([act.seek(t).joint_positions()[j] for t in ts])
        return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1)

    s = steps(out)
    inner = np.linalg.norm(np.diff(out.joint_positions()[:, j], axis=0), axis=-1).max(axis=1)
    # the step across the loop is like an ordinary frame step, not a jump
    assert s.max() < 1.5 * inner.max()
    assert s.max() < 1.5 * max(steps(ca).max(), steps(cb).max())


def test_blend_motions_bad_input(walks, shared_data):
    a, b = walks
    other = animkit.load(shared_data / "bvh/cmu_cgspeed_delfem2/walk.bvh")
    with pytest.raises(MotionError, match=r"motions\[1\].*different skeleton"):
        blend_motions([a, other], [1, 1], align="none")
    for w, match in (([1, -1], "non-negative"), ([np.nan, 1], "finite"), ([0, 0], "sum to zero")):
        with pytest.raises(MotionError, match=match):
            blend_motions([a, b], w, align="none")
    with pytest.raises(MotionError, match=r"key_times\[1\] out of order"):
        blend_motions([a, b], [1, 1], key_times=[[0.0, 1.0, 2.0], [0.0, 1.5, 1.0]])
    with pytest.raises(MotionError, match="same number of keys"):
        blend_motions([a, b], [1, 1], key_times=[[0.0, 1.0, 2.0], [0.0, 1.5]])
    with pytest.raises(MotionError, match="align"):
        blend_motions([a, b], [1, 1], align="fast")


# ---------------------------------------------------------------- blend spaces


def _gradient_band_brute(pts, x):
    n = len(pts)
    h = np.empty(n)
    for i in range(n):
        h[i] = min(
            max(
                0.0,
                1 - np.dot(x - pts[i], pts[j] - pts[i]) / np.dot(pts[j] - pts[i], pts[j] - pts[i]),
            )
            for j in range(n)
            if j != i
        )
    return h / h.sum()


@pytest.fixture(scope="module")
def examples(shared_data):
    names = [
        "dataset-2_walk_normal_001",
        "dataset-2_walk-turn-left_normal_001",
        "dataset-2_walk-turn-right_normal_001",
        "dataset-2_run_normal_001",
    ]
    return [animkit.load(shared_data / LOCO / f"{n}.bvh") for n in names]


@pytest.mark.parametrize("method", ["gradient_band", "barycentric", "rbf"])
def test_blend_space_weights(examples, method):
    bs = BlendSpace(examples, method=method)
    p = bs.parameters
    assert p.shape == (4, 2)
    for i in range(4):
        assert np.array_equal(bs.weights(p[i]), np.eye(4)[i])
    rng = np.random.default_rng(22)
    lo, hi = p.min(0), p.max(0)
    for x in rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), size=(50, 2)):
        w = bs.weights(x)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    scale = hi - lo
    if method == "gradient_band":
        for x in rng.uniform(lo, hi, size=(20, 2)):
            assert np.allclose(bs.weights(x), _gradient_band_brute(p / scale, x / scale))
    if method == "barycentric":
        from scipy.spatial import Delaunay

        tri = Delaunay(p / scale)
        for x in rng.uniform(lo, hi, size=(40, 2)):
            if tri.find_simplex(x / scale) >= 0:  # inside: the weights reproduce the point
                assert np.allclose(bs.weights(x) @ p, x)


def test_blend_space_parameters_and_1d(examples):
    speed_turn = np.stack([measure_parameters(m) for m in examples])
    assert speed_turn[3, 0] > 2 * speed_turn[0, 0]  # the run is faster
    assert speed_turn[1, 1] * speed_turn[2, 1] < 0  # left and right turn opposite ways
    assert abs(speed_turn[0, 1]) < 0.2 * abs(speed_turn[1, 1])
    for method in ("gradient_band", "barycentric", "rbf"):
        bs = BlendSpace([examples[0], examples[3]], [1.0, 3.0], method=method)
        assert np.allclose(bs.weights(1.0), [1, 0]) and np.allclose(bs.weights(3.0), [0, 1])
        if method == "barycentric":
            assert np.allclose(bs.weights(1.5), [0.75, 0.25])
    with pytest.raises(MotionError, match="coincident"):
        BlendSpace(examples[:3], [[1.0, 0.0], [2.0, 0.0], [1.0, 0.0]])
    with pytest.raises(MotionError, match="parameters must be"):
        BlendSpace(examples[:2], [[1.0, 0.0, 3.0], [2.0, 0.0, 1.0]])


def test_blend_space_motion_sample_and_plot(examples, tmp_path):
    bs = BlendSpace(examples[:3])
    m0 = bs.motion(bs.parameters[0])
    k = bs.key_times[0]
    f0 = round(k[0] / examples[0].frame_time)
    ref = examples[0].joint_positions()[f0 : f0 + m0.num_frames]
    j = _body_joints(m0)
    assert np.abs(m0.joint_positions()[:, j] - ref[:, j]).max() < 1e-6
    mid = bs.parameters.mean(axis=0)
    assert bs.motion(mid).duration == pytest.approx(bs.duration(mid), abs=examples[0].frame_time)
    p = bs.sample(mid, 0.3)
    assert p.skeleton is examples[0].skeleton
    out = bs.plot_weights(tmp_path / "weights.png", resolution=12)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
