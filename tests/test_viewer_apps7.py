"""The four interpolation apps' logic, server side (no browser): viewers without their loop
thread, driven by ``tick``; poses are checked against scipy or against forward kinematics of
the source motions' own frames (distances between joints: the same pose wherever it stands)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist
from scipy.spatial.transform import Rotation, Slerp

from animkit.kinematics import forward_kinematics
from animkit.viewer.framework import timeline_svg

WALKS = "bvh/bandai_namco/locomotion/dataset-2_walk_normal_001.bvh"
TIRED = "bvh/bandai_namco/locomotion/dataset-1_walk_tired_002.bvh"
SPACE = [
    "bvh/bandai_namco/locomotion/dataset-2_walk_normal_001.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_run_normal_001.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_walk-turn-left_normal_001.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_walk-turn-right_normal_001.bvh",
]


def rot(q):
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def shape(points) -> np.ndarray:
    """Distances between all joints: the pose, wherever it stands and faces."""
    return pdist(np.asarray(points, dtype=float))


def fk_shape(posture, scale) -> np.ndarray:
    return shape(forward_kinematics(posture).positions * scale)


# ---------------------------------------------------------------------- posture interpolation


def test_posture_interpolation_slerps_every_joint(make_viewer):
    v = make_viewer()
    v.switch_app("Posture interpolation")
    app = v.app
    m = app.motion
    ta, tb = app.times
    a, b = m.posture_at(m.start_time + ta), m.posture_at(m.start_time + tb)
    scale = app.base.display_scale
    for w in (0.0, 0.3, 1.0):
        app.set_weight(w)
        mid = app.blended()["mid"]
        # every joint below the root: scipy's slerp of the two frames' local rotations
        for j in range(1, len(m.skeleton)):
            want = Slerp([0, 1], rot([a.rotations[j], b.rotations[j]]))([w])
            assert (want.inv() * rot(mid.rotations[j])).magnitude()[0] < 1e-6, (w, j)
        drawn = app.views["mid"].positions
        if w == 0.0:
            np.testing.assert_allclose(shape(drawn), fk_shape(a, scale), atol=1e-6)
        if w == 1.0:
            np.testing.assert_allclose(shape(drawn), fk_shape(b, scale), atol=1e-6)
        # its colour goes from A's orange to B's blue
        want_rgb = np.rint((1 - w) * np.array([226, 132, 86]) + w * np.array([64, 112, 214]))
        assert tuple(app.views["mid"].colour) == tuple(int(c) for c in want_rgb)
    # A and B stand left and right, the blend between them
    xs = [app.views[k].positions[app.views[k].body, 0] for k in ("a", "mid", "b")]
    assert xs[0] < -1.0 and xs[2] > 1.0 and abs(xs[1]) < 0.6


def test_posture_interpolation_d_pins_the_root(make_viewer):
    v = make_viewer()
    v.switch_app("Posture interpolation")
    app = v.app
    app.set_weight(1.0)
    body = app.views["mid"].body
    free = app.views["mid"].positions[body].copy()
    assert np.hypot(free[0], free[2]) > 0.2  # B stands ahead of A in the walk
    v.press("D")
    assert app.pin
    pinned = app.views["mid"].positions[body]
    assert np.hypot(pinned[0], pinned[2]) < 1e-6
    assert abs(pinned[1] - free[1]) < 1e-9  # only the horizontal position is pinned


def test_posture_averaging_is_the_karcher_mean(make_viewer):
    v = make_viewer()
    v.switch_app("Posture interpolation")
    app = v.app
    app.mode_dd.value = "Average of several (Karcher)"
    v.run_pending()
    app._set_mode()
    for s, w in zip(app.avg_sliders, (0.1, 0.5, 0.3, 0.1), strict=True):
        s.value = w
    app._set_inputs()
    poses = app.blended()
    w = np.array([0.1, 0.5, 0.3, 0.1])
    mean = poses["mean"]
    for j in range(1, len(app.motion.skeleton)):
        m = rot(mean.rotations[j])
        logs = np.stack(
            [(m.inv() * rot(poses[f"p{i}"].rotations[j])).as_rotvec()[0] for i in range(4)]
        )
        # at the weighted Karcher mean the weighted tangent vectors cancel
        assert np.linalg.norm(w @ logs) < 1e-8, j
    assert set(app.views) == {"p0", "p1", "p2", "p3", "mean"}
    assert len(app.framing_points()) > 0


# ---------------------------------------------------------------------- keyframe playback


def test_keyframe_playback_keys_are_mocap_frames(make_viewer):
    v = make_viewer()
    v.switch_app("Keyframe playback")
    app = v.app
    mocap, km = app.mocap, app.km
    scale = app.base.display_scale
    times = km.key_times
    frames = np.rint((times - mocap.start_time) / mocap.frame_time).astype(int)
    np.testing.assert_allclose(times, mocap.start_time + frames * mocap.frame_time, atol=1e-9)
    # the key postures laid out to the side are the mocap's frames at the key times
    shown = np.unique(np.linspace(0, len(times) - 1, min(8, len(times))).round()).astype(int)
    assert len(app.key_views) == len(shown)
    for view, k in zip(app.key_views, shown, strict=True):
        np.testing.assert_allclose(
            shape(view.positions), fk_shape(mocap.posture(frames[k]), scale), atol=1e-6
        )
        assert view.positions[view.body, 0] < -1.0  # in the row on the left
    # the keys are ticks on the timeline
    track = app.tracks()[0]
    np.testing.assert_allclose(track.keys, times - km.start_time)
    assert timeline_svg(app.tracks()).count("class='key'") == len(times)


def test_keyframe_playback_step_holds_the_previous_key(make_viewer):
    v = make_viewer()
    v.switch_app("Keyframe playback")
    app = v.app
    app.curve_dd.value = "step"
    app._set_curve()
    assert app.km.interpolation == "step"
    times = app.km.key_times
    t = 0.5 * (times[3] + times[4])  # between keys 3 and 4
    v.seek(t - app.km.start_time)
    frame = round((times[3] - app.mocap.start_time) / app.mocap.frame_time)
    drawn = app.kf_player.view.positions
    want = fk_shape(app.mocap.posture(frame), app.base.display_scale)
    np.testing.assert_allclose(shape(drawn), want, atol=1e-6)
    assert "step" in app.info.content


def test_keyframe_error_is_the_largest_joint_error():
    from animkit.data import load_default
    from animkit.interpolation import reduce_keyframes
    from animkit.viewer.apps.keyframe_playback import max_error

    m = load_default().motion("walk", 30.0)
    km = reduce_keyframes(m, 0.05)
    worst = 0.0
    for f in range(m.num_frames):  # brute force, frame by frame
        a = forward_kinematics(km.posture_at(m.start_time + f * m.frame_time)).positions
        b = forward_kinematics(m.posture(f)).positions
        worst = max(worst, float(np.linalg.norm(a - b, axis=1).max()))
    assert max_error(m, km) == pytest.approx(worst, rel=1e-9)
    assert worst <= 0.05 + 1e-9


# ---------------------------------------------------------------------- motion interpolation


def test_motion_interpolation_walks_on_without_jumps(make_viewer):
    v = make_viewer()
    v.switch_app("Motion interpolation")
    app = v.app
    view = app.player.view
    dt = 1 / 30
    track = []
    for k in range(int(3 * app.player.action.clip.duration / dt)):  # three cycles
        if k == 40:
            app.set_weight(0.9)  # a weight change mid-cycle
        if k == 70:
            v.press("A")  # alignment off
        v.tick(dt)
        track.append(view.positions[view.body].copy())
    steps = np.linalg.norm(np.diff(np.array(track)[:, [0, 2]], axis=0), axis=1)
    assert steps.max() < 4.0 * dt * 3.5  # never more than a run's step per frame: no jump
    travelled = np.linalg.norm(track[-1][[0, 2]] - track[0][[0, 2]])
    assert travelled > 3.0  # it walked on, cycle after cycle
    assert not app.aligned and "no time alignment" in app.info.content
    # the inputs walk beside the blend
    for iv in app.input_views:
        gap = np.linalg.norm((iv.positions[iv.body] - view.positions[view.body])[[0, 2]])
        assert 0.5 < gap < 1.4


def test_motion_interpolation_alignment_reduces_foot_sliding(make_viewer, shared_data):
    v = make_viewer([shared_data / WALKS, shared_data / TIRED])
    v.switch_app("Motion interpolation")
    app = v.app
    assert app.keys_how == "heel strikes"
    assert app.names == ("dataset-2_walk_normal_001.bvh", "dataset-1_walk_tired_002.bvh")
    aligned = app.sliding
    v.press("A")
    assert app.sliding > 1.2 * aligned  # unaligned steps slide
    assert max(app.sliding_in) < aligned * 1.5


# ---------------------------------------------------------------------- multiple interpolation


def test_blend_space_app_plays_the_example_at_its_point(make_viewer):
    v = make_viewer()
    v.switch_app("Multiple-motion interpolation")
    app = v.app
    assert app.names == ["idle", "walk", "run", "wave"]
    walk = app.motions[1]
    app.set_point(app.params[1])  # exactly at the walk
    np.testing.assert_array_equal(app.weights(), [0.0, 1.0, 0.0, 0.0])
    v.seek(0.37)
    assert app.duration() == pytest.approx(walk.duration)
    want = fk_shape(walk.posture_at(0.37), app.base.display_scale)
    np.testing.assert_allclose(shape(app.view.positions), want, atol=1e-6)
    # a drag of the handle over the plane moves the point; the weights follow
    app._dragged(np.array([2.8, 0.3, -0.8]), np.array([1.0, 0, 0, 0]), "update")
    w = app.weights()
    assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    assert w[2] + w[3] > 0.5  # towards the run and the wave
    assert [float(s.value) for s in app.sliders] == pytest.approx(list(app.point()))
    assert "run" in app.weights_md.content and "wave" in app.labels[3].text


def test_blend_space_app_takes_loaded_locomotion(make_viewer, shared_data):
    v = make_viewer([shared_data / f for f in SPACE])
    v.switch_app("Multiple-motion interpolation")
    app = v.app
    assert app.names == ["walk", "run", "walk-turn-left", "walk-turn-right"]
    assert app.keys_how == "heel strikes"
    assert app.params[1, 0] > 1.5 * app.params[0, 0]  # the run is faster
    assert app.params[2, 1] * app.params[3, 1] < 0  # the turns go opposite ways
    for i in range(4):
        app.set_point(app.params[i])
        np.testing.assert_array_equal(app.weights(), np.eye(4)[i])
    for _ in range(5):
        v.tick(1 / 30)
