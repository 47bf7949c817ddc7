"""Editing motions: concatenation, mirroring, scaling and axis changes (animkit.editing)."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import AnimkitWarning, Motion, MotionError, editing
from animkit.data import load_default


@pytest.fixture(scope="module")
def walk():
    return load_default().motion("walk", fps=30)


def test_concatenate(walk):
    both = editing.concatenate([walk[:10], walk[10:]])
    assert np.array_equal(both.rotations, walk.rotations)
    with pytest.raises(MotionError, match="frame times"):
        editing.concatenate([walk, walk.resample(120)])
    other = animkit.load("builtin:idle")
    with pytest.raises(MotionError, match="skeleton"):
        editing.concatenate([walk, other.replace(skeleton=other.skeleton.scaled(2))])


def _check_mirrored_positions(src: Motion, out: Motion, axis: int = 0, atol=1e-9):
    """The oracle: world positions of the mirror are the reflected positions of the
    counterparts (computed by FK of the input, reflected here)."""
    p = src.joint_positions()
    q = out.joint_positions()
    perm = src.skeleton.mirror_indices()
    m = np.ones(3)
    m[axis] = -1
    assert np.abs(q[:, perm] * m - p).max() <= atol * max(src.skeleton.height(), 1.0)


def test_mirror_symmetric_skeleton(walk):
    m = editing.mirror(walk)
    _check_mirrored_positions(walk, m)
    back = editing.mirror(m)
    assert np.allclose(np.abs(np.sum(back.rotations * walk.rotations, -1)), 1, atol=1e-9)


def test_mirror_left_right_frames_differ_by_a_roll(shared_data):
    # regression: the symmetry check looked at offsets only. Bandai's bones point along local
    # +X on both sides, so left and right segment frames differ by a roll; the old mirror
    # either warned and gave wrong positions. Now the positions are exact.
    m = animkit.load(shared_data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", AnimkitWarning)
        out = editing.mirror(m)
    _check_mirrored_positions(m, out, atol=1e-9)


def test_mirror_warns_on_asymmetric_skeleton(walk):
    sk = walk.skeleton
    off = np.array(sk.offsets)
    off[sk.index("left_thigh")] += [0.05, 0, 0]
    bent = walk.replace(skeleton=animkit.Skeleton(sk.names, sk.parents, off))
    with pytest.warns(AnimkitWarning, match="symmetric"):
        editing.mirror(bent)


def test_scale_transform_convert(walk):
    s = editing.scale(walk, 100.0)
    assert np.allclose(s.joint_positions(), 100 * walk.joint_positions())
    z = editing.convert(walk, up="z")  # the file's +Z becomes +Y
    p, q = walk.joint_positions(), z.joint_positions()
    assert np.allclose(q[..., 1], p[..., 2]) and np.allclose(q[..., 2], -p[..., 1])
    for up in ("x", "y", "z", "-x", "-y", "-z"):
        mat = editing.up_axis_matrix(up)
        axis = np.zeros(3)
        axis["xyz".index(up[-1])] = -1.0 if up.startswith("-") else 1.0
        assert np.allclose(mat @ axis, [0, 1, 0]), up
        assert np.isclose(np.linalg.det(mat), 1.0)
    assert editing.convert(walk) is walk
    with pytest.raises(MotionError):
        editing.up_axis_matrix("w")
