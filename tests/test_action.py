"""Playback state: Action over any clip (clip protocol, loop rule, root motion)."""

from __future__ import annotations

import numpy as np
import pytest

import animkit
from animkit import Action, Clip, KeyframeMotion, Motion, MotionError
from animkit.data import load_default


@pytest.fixture(scope="module")
def data():
    return load_default()


def test_both_motion_kinds_follow_the_clip_protocol(data):
    km = data.motions["walk"]
    m = km.to_motion(30)
    for clip in (km, m):
        assert isinstance(clip, Clip)
        arr = clip.sample_arrays([clip.start_time, clip.start_time + clip.duration / 2])
        assert arr.rotations.shape == (2, len(clip.skeleton), 4)
        assert arr.root_positions.shape == (2, 3)
    assert m.frame_time == pytest.approx(1 / 30) and km.frame_time is None


def test_loop_plays_every_frame_once_per_cycle():
    # regression: the viewer wrapped at duration + frame_time while the clip looped at
    # duration, so frames 0 and 1 played twice. One rule: the period is the clip's duration.
    sk = load_default().skeleton
    f = 10
    root = np.zeros((f, 3))
    root[:, 0] = np.arange(f)  # frame index readable from the root's x
    m = Motion(sk, np.broadcast_to([1.0, 0, 0, 0], (f, len(sk), 4)), root, 0.125)
    a = Action(m, root_motion=False)
    seen = [a.posture().root_position[0]]
    for _ in range(3 * (f - 1)):
        seen.append(a.step(0.125).root_position[0])
    seen = np.round(seen, 6)
    # one cycle is frames 0..8 then frame 9 == the next cycle's frame 0 instant
    assert list(seen[: f - 1]) == list(range(f - 1))
    assert a.cycle == 3
    assert seen[f - 1] == 0.0 and seen[f] == 1.0  # wrapped exactly once at t = duration


def test_root_motion_carries_the_walk_forward_without_jumps(data):
    walk = data.motions["walk"]
    dt = 1 / 60
    a = Action(walk)
    b = Action(walk, root_motion=False)
    pa = np.array([a.step(dt).joint_positions()[0] for _ in range(600)])  # 10 s
    pb = np.array([b.step(dt).joint_positions()[0] for _ in range(600)])
    step_a = np.linalg.norm(np.diff(pa, axis=0), axis=-1)
    step_b = np.linalg.norm(np.diff(pb, axis=0), axis=-1)
    assert step_b.max() > 2.0  # in place: it jumps back metres at each loop
    assert step_a.max() < 3 * np.median(step_a)  # carried on: no jump
    per_cycle = walk.to_motion(60).root_positions
    travel = per_cycle[-1, 2] - per_cycle[0, 2]
    assert pa[-1, 2] - pa[0, 2] == pytest.approx(10 / walk.duration * travel, rel=0.05)


def test_root_motion_of_a_turning_clip_turns_each_cycle(shared_data):
    m = animkit.load(
        shared_data / "bvh/bandai_namco/locomotion/dataset-2_walk-turn-left_normal_001.bvh"
    )
    a = Action(m)
    face = animkit.trajectory.facing_angles(m)
    q, _ = a.cycle_transform(1)
    turn = 2 * np.arctan2(q[2], q[0])
    assert turn == pytest.approx(face[-1] - face[0], abs=1e-9)
    # at the loop the body's ground position continues from where the cycle ended
    a.seek(m.duration - 1e-9)
    end = a.posture().joint_positions()[1]
    a.seek(m.duration)
    start = a.posture().joint_positions()[1]
    assert np.linalg.norm((end - start)[[0, 2]]) < 1e-3 * m.skeleton.height()


def test_clamped_actions_and_bad_input(data):
    km = data.motions["wave"]
    a = Action(km, loop=False)
    a.step(100.0)
    assert a.finished and a.time == pytest.approx(km.start_time + km.duration)
    assert isinstance(km, KeyframeMotion)
    a.seek(-5)
    assert a.time == pytest.approx(km.start_time)
    with pytest.raises(MotionError):
        a.step(np.nan)
    with pytest.raises(MotionError):
        Action("walk")
