"""Foot contacts, contact events and foot sliding (oracles: motions built with known contacts)."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import Motion, MotionError
from animkit import rotations as R
from animkit.contacts import contact_events, find_feet, foot_contacts, foot_sliding
from animkit.data import humanoid_skeleton


def _lift_motion(fps=30.0, slide=0.0):
    """Rest pose standing; lifted by 0.4 m and moving fast in [1, 2) s; back down after.
    While down, the root slides along +X at ``slide`` m/s."""
    sk = humanoid_skeleton()
    f = int(3 * fps) + 1
    t = np.arange(f) / fps
    root = np.tile(sk.offsets[0], (f, 1))
    up = (t >= 1.0) & (t < 2.0)
    root[up, 1] += 0.4
    root[:, 0] += slide * t
    root[up, 2] += 3.0 * (t[up] - 1.0)  # moving fast in the air
    root[t >= 2.0, 2] += 3.0
    return Motion(sk, R.quat_identity((f, len(sk))), root, 1 / fps), t, up


def test_feet_by_name():
    sk = humanoid_skeleton()
    assert [sk.names[i] for i in find_feet(sk)] == [
        "left_foot",
        "left_toes",
        "right_foot",
        "right_toes",
    ]


@pytest.mark.parametrize("fps", [30.0, 120.0])
def test_contacts_and_events_of_a_known_motion(fps):
    m, _t, up = _lift_motion(fps)
    c = foot_contacts(m)
    assert c.shape == (m.num_frames, 4)
    assert np.array_equal(c, np.repeat(~up[:, None], 4, axis=1))
    ev = contact_events(m)
    ups = [e for e in ev if e.kind == "up"]
    downs = [e for e in ev if e.kind == "down"]
    assert len(ups) == 4 and len(downs) == 4
    assert all(abs(e.time - 1.0) < 0.5 / fps for e in ups)
    assert all(abs(e.time - 2.0) < 0.5 / fps for e in downs)
    assert sorted({e.joint for e in ev}) == sorted(find_feet(m.skeleton))


def test_median_filter_removes_chatter():
    m, _t, _up = _lift_motion(30.0)
    # a one-frame hop in the standing phase is chatter; raw thresholds see it
    root = np.array(m.root_positions)
    root[10, 1] += 0.4
    hop = m.replace(root_positions=root)
    assert foot_contacts(hop)[10].all()
    assert not foot_contacts(hop, filter_window=1)[10].any()


def test_foot_sliding_is_the_planted_feet_speed():
    m, _t, _up = _lift_motion(30.0, slide=0.05)
    c = foot_contacts(m)
    assert foot_sliding(m, c) == pytest.approx(0.05, rel=1e-9)
    still, _, _ = _lift_motion(30.0)
    assert foot_sliding(still) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(MotionError, match="contacts must have shape"):
        foot_sliding(m, c[:, :2])


def test_real_walk_alternates_feet(shared_data):
    m = animkit.load(shared_data / "bvh/bandai_namco/locomotion/dataset-2_walk_normal_001.bvh")
    feet = find_feet(m.skeleton, m)
    assert [m.skeleton.names[i] for i in feet] == ["Foot_L", "Toes_L", "Foot_R", "Toes_R"]
    c = foot_contacts(m)
    walking = slice(40, 230)
    # one foot is planted most of the time, both are rarely in the air
    assert (c[walking].any(axis=1)).mean() > 0.9
    heel_downs = [e for e in contact_events(m, c) if e.kind == "down" and e.foot in (0, 2)]
    sides = [e.foot for e in heel_downs if 40 <= e.frame < 230]
    assert len(sides) >= 6
    assert np.mean(np.diff(sides) != 0) > 0.8  # left, right, left, ...
    # frame-rate independence: the same walk at 60 fps plants the feet at the same times
    c60 = foot_contacts(m.resample(60))
    assert np.mean(c60[::2][: len(c)] == c[: len(c60[::2])]) > 0.9
    # a mocap walk hardly slides: a few cm/s
    assert foot_sliding(m) < 0.1 * 137.0
