"""The motion transition, motion deformation and retargeting apps' logic, server side (no
browser): viewers without their loop thread, driven by ``tick``, ``press`` and ``click`` as the
viewer's loop does. Oracles: the clips' own intervals (the sequence of clips played, where the
blends lie), forward kinematics of the source motions and key postures, the course's figures
(key 0.80 s, blend-in 0.70 s, blend-out 0.50 s, the hand 0.2 m down), scipy rotations, and a BVH
written by the app read back with the loader."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from animkit.kinematics import forward_kinematics
from animkit.viewer.framework import Track, timeline_svg

FT = 1 / 30
LOCOMOTION = "bvh/bandai_namco/locomotion"


def run(v, seconds: float, every=None) -> list:
    """Tick the viewer for ``seconds`` (frames of 1/30 s); ``every(app)`` is recorded per
    frame."""
    out = []
    for _ in range(round(seconds / FT)):
        v.tick(FT, readout=False)
        if every is not None:
            out.append(every(v.app))
    return out


# ---------------------------------------------------------------------- the timeline strip


def test_timeline_window_scrolls_and_draws_now():
    """With a window the axis spans it: a row placed at its offset is drawn where the window
    puts it, parts outside are clipped, and the current-time line crosses every row."""
    rows = [
        Track("previous", 2.0, None, spans=((0.0, 0.5), (1.5, 2.0)), offset=1.0),
        Track("next", 2.0, 0.25, spans=((0.0, 0.5),), keys=(1.0,), offset=2.5),
    ]
    width, label_w = 280, 70
    w = width - label_w - 4
    svg = timeline_svg(rows, width=width, window=(0.75, 5.75), now=2.75)

    def x(t):  # independent: the window maps linearly onto the bar area
        return label_w + w * (min(max(t, 0.75), 5.75) - 0.75) / 5.0

    now = re.search(r"class='now all' x1='([\d.]+)'", svg)
    assert now and abs(float(now.group(1)) - x(2.75)) < 0.06
    rects = [
        (float(a), float(b))
        for a, b in re.findall(
            r"<rect (?:class='span' )?x='([\d.]+)' y='\d+' width='([\d.]+)'", svg
        )
    ]
    # previous: bar 1.0..3.0, bands 1.0..1.5 and 2.5..3.0; next: bar 2.5..4.5, band 2.5..3.0
    want = [(1.0, 3.0), (1.0, 1.5), (2.5, 3.0), (2.5, 4.5), (2.5, 3.0)]
    assert len(rects) == len(want)
    for (xa, wd), (a, b) in zip(rects, want, strict=True):
        assert abs(xa - x(a)) < 0.06 and abs(wd - (x(b) - x(a))) < 0.1
    key = re.search(r"class='key' x1='([\d.]+)'", svg)
    assert abs(float(key.group(1)) - x(3.5)) < 0.06
    # a band wholly before the window is left out; the axis is labelled with the window
    svg2 = timeline_svg(rows, width=width, window=(3.6, 8.6), now=4.0)
    assert svg2.count("class='span'") == 0 and "3.6 s" in svg2 and "8.60 s" in svg2
    # without a window: as before (0 .. the longest track), no line across the rows
    plain = timeline_svg([Track("a", 2.0, 0.5)], width=width)
    assert "class='now all'" not in plain and ">0<" in plain and "2.00 s" in plain


def test_special_hotkeys_reach_the_app(make_viewer):
    """viser spells special keys in lower case ("space", "arrowup"): the viewer passes the
    app's own spelling whatever the case it is pressed in."""
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    before = list(app.seq.queued)
    v.press("ArrowUp")
    v.press("arrowup")
    assert app.seq.queued == [*before, 1, 2]


# ---------------------------------------------------------------------- motion transition


def test_transition_plays_the_queue_in_order_blending_over_the_intervals(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    assert app.names == ["walk", "run", "slow walk"] and app.mode == "transition"
    run(v, 0.2)
    v.press("2")
    v.press("3")
    assert app.seq.queued == [1, 2]

    def rec(a):
        items = {round(x[1], 6): x for x in a.timeline_items()}
        return a.time(), a.seq.state, a.seq.weight, a.indices(), a.colour(), items

    frames = run(v, 7.0, rec)
    played = [frames[0][3][1]]
    for f in frames:
        if f[3][1] != played[-1]:
            played.append(f[3][1])
    assert played[:3] == [0, 1, 2]  # walk, then run, then the slow walk
    assert played[3:] in ([], [2], [2, 2]) and all(p == 2 for p in played[2:])  # it repeats
    # every blended frame lies in the overlap of the previous clip's blend-out interval and
    # the next clip's blend-in interval (the clips' own fields, in stream time)
    blended = [f for f in frames if f[1] == "transition"]
    assert len(blended) > 10
    clips = app.clips
    for t, _, w, (prev, cur, _), rgb, items in blended:
        starts = sorted(items)
        mine = max(s for s in starts if s <= t + 1e-9)  # the incoming clip's start
        before = max(s for s in starts if s < mine)
        i_cur, a_cur = items[mine][0], items[mine][1]
        i_prev, a_prev = items[before][0], items[before][1]
        assert (i_prev, i_cur) == (prev, cur)
        cb, cp = clips[cur], clips[prev]
        assert a_cur - 1e-9 <= t <= a_cur + (cb.blend_in - cb.begin) + FT
        assert a_prev + (cp.blend_out - cp.begin) - 1e-9 <= t <= a_prev + cp.duration + FT
        assert 0.0 <= w <= 1.0
        # the colour blends between the two clips' colours by the weight
        want = np.rint((1 - w) * np.array(app.colours[prev]) + w * np.array(app.colours[cur]))
        assert np.abs(np.array(rgb) - want).max() <= 1
    # the drawn character never jumps: no joint moves further in a frame than twice the
    # largest frame-to-frame move of the clips themselves (FK of their own frames)
    v2 = make_viewer()
    v2.switch_app("Motion transition")
    app2 = v2.app
    v2.press("2")
    v2.press("3")
    drawn = np.array(run(v2, 7.0, lambda a: a.view.positions.copy()))
    step = np.linalg.norm(np.diff(drawn, axis=0), axis=-1).max()
    own = (
        max(
            np.linalg.norm(np.diff(c.motion.joint_positions(), axis=0), axis=-1).max()
            for c in app2.clips
        )
        * app2.base.display_scale
    )
    assert step <= 2.0 * own, (step, own)


def test_transition_d_cycles_modes_and_connection_starts_at_the_end(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    seen = [app.mode]
    for _ in range(3):
        v.press("D")
        seen.append(app.mode)
    assert seen == ["transition", "connection", "inertialization", "transition"]
    v.press("D")  # connection: the next clip starts at the previous one's end, no blend
    v.press("2")
    states = run(v, 5.0, lambda a: (a.seq.state, a.timeline_items()))
    assert all(s != "transition" for s, _ in states)
    _, items = states[-1]
    walk = app.clips[0]
    first_run = next(x for x in items if x[0] == 1)
    assert abs(first_run[1] - walk.duration) < 1e-9  # run begins where the walk ended
    v.press("D")  # inertialization: switch at the blend-out start, the offset decays
    v.press("3")
    states = run(v, 6.0, lambda a: (a.seq.state, a.indices()))
    assert any(s == "transition" for s, _ in states)
    assert states[-1][1][1] == 2


def test_transition_click_and_up_queue_the_next_in_cycle(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.click((0.0, 1.0, 5.0), (0.0, 0.0, -1.0))  # anywhere in the scene
    assert app.seq.queued == [1]
    v.press("arrowup")
    v.press("arrowup")
    assert app.seq.queued == [1, 2, 0]
    assert "Queue: **run (blue)** → **slow walk (red)** → **walk (orange)**" in app.info.content


def test_transition_timeline_rows_and_window(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.press("2")
    run(v, 2.0)
    t = app.time()
    t0, t1, now = app.timeline_window()
    assert (t0, t1, now) == pytest.approx((t - 2.0, t + 3.0, t))
    rows = app.tracks()
    assert [r.name for r in rows[:3]] == ["previous", "transition", "next"]
    items = app.timeline_items()
    for r in (rows[0], rows[2]):  # each clip's blend intervals as bands, at its start
        i = next(x[0] for x in items if abs(x[1] - r.offset) < 1e-9)
        c = app.clips[i]
        assert r.duration == pytest.approx(c.duration)
        assert r.spans[0] == pytest.approx((0.0, c.blend_in - c.begin))
        assert r.spans[1] == pytest.approx((c.blend_out - c.begin, c.duration))
    v.refresh_readout()
    svg = v.strip.content
    assert "class='now all'" in svg and f"{t1:.2f} s" in svg


def test_transition_seek_back_replays_what_was_queued(make_viewer):
    """Scrubbing back plays the stream again with the clips queued (and the modes chosen) at
    the times they were: the same poses at the same times."""
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    run(v, 0.5)
    v.press("2")
    run(v, 1.0)
    v.press("D")  # connection from here on
    v.press("3")
    poses = {}
    for _ in range(4):
        run(v, 1.0)
        poses[round(app.time(), 6)] = (app.view.positions.copy(), app.indices())
    assert app.indices()[1] == 2  # the slow walk plays
    v.seek(0.2)  # before anything was queued
    assert app.time() == pytest.approx(0.2) and app.mode == "transition"
    assert app.seq.queued == [] and app.indices()[1] == 0
    for t, (pos, ix) in sorted(poses.items()):
        v.seek(t)
        assert app.time() == pytest.approx(t)
        assert app.indices() == ix
        np.testing.assert_allclose(app.view.positions, pos, atol=1e-6)
    assert app.mode == "connection"
    # asking anew after scrubbing back replaces what came later (the mode change, the 3)
    v.seek(1.0)
    v.press("1")
    assert [(w, a) for _, w, a in app.journal] == [("queue", 1), ("queue", 0)]
    run(v, 4.0)
    assert app.mode == "transition" and 2 not in {app.indices()[1], *app.seq.queued}
    # the slider scrubs the stream: its range ends where the clips placed so far end
    t, d, ft = app.clock()
    assert t == pytest.approx(app.time()) and d >= t and ft == pytest.approx(1 / 30)


def test_transition_uses_three_walks_of_the_folder(make_viewer, shared_data):
    v = make_viewer(folder=shared_data / LOCOMOTION)
    v.switch_app("Motion transition")
    app = v.app
    assert len(app.clips) == 3 and all("walk" in e.name for e in app._folder_cache.values())
    skeleton = app.clips[0].motion.skeleton
    assert all(c.motion.skeleton.is_equivalent(skeleton) for c in app.clips)
    assert app.base.display_scale < 0.05  # the Bandai files are in cm
    v.press("2")
    played = {ix[1] for ix in run(v, 4.0, lambda a: a.indices())}
    assert played == {0, 1}


# ---------------------------------------------------------------------- motion deformation


def hand_drop(app) -> float:
    """How far (display metres) the key posture's effector lies below the original's at the
    key time (FK of the source motion's own posture)."""
    m = app.motion
    orig = forward_kinematics(m.posture_at(m.start_time + app.key_time)).positions
    key = forward_kinematics(app.key_posture).positions
    return float(orig[app.effector, 1] - key[app.effector, 1]) * app.scale


def test_deformation_defaults_are_the_course_punch(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    assert app.source_name == "punch"
    assert (app.key_time, app.blend_in, app.blend_out) == (0.80, 0.70, 0.50)
    assert app.motion.skeleton.names[app.effector] == "right_hand"
    assert hand_drop(app) == pytest.approx(0.2, abs=1e-3)  # the hand 0.2 m down by IK
    # IK turned only the joints on the path from the root to the hand; the feet stay put
    m = app.motion
    sk = m.skeleton
    src = m.posture_at(m.start_time + 0.8)
    path = set()
    j = app.effector
    while j >= 0:
        path.add(j)
        j = int(sk.parents[j])
    off = [k for k in range(len(sk)) if k not in path]
    np.testing.assert_allclose(app.key_posture.rotations[off], src.rotations[off], atol=1e-12)
    orig = forward_kinematics(src).positions
    key = forward_kinematics(app.key_posture).positions
    feet = [sk.index(n) for n in ("left_foot", "right_foot")]
    np.testing.assert_allclose(key[feet], orig[feet], atol=1e-9)


def test_deformation_reaches_the_key_pose_at_the_key_time(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    dv, ov = app.deformed_player.view, app.original_player.view
    m = app.motion
    v.seek(app.key_time)  # the frame at 0.80 s (24 frames of 1/30 s)
    want = forward_kinematics(app.key_posture).positions * dv.scale + dv.offset
    np.testing.assert_allclose(dv.positions, want, atol=1e-6)
    # outside [key - blend-in, key + blend-out] = [0.1, 1.3] s the deformed is the original,
    # drawn beside it (the two slots differ by a shift only)
    for t in (0.0, 0.05, 1.35, m.duration):
        v.seek(t)
        shift = dv.offset - ov.offset
        np.testing.assert_allclose(dv.positions, ov.positions + shift, atol=1e-9)
    v.seek(0.5)  # inside: moved
    assert np.abs(dv.positions - (ov.positions + dv.offset - ov.offset)).max() > 0.01


def test_deformation_window_slider_sets_key_and_blends(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    app.window_slider.value = (0.5, 0.7, 0.9)  # as the three thumbs would
    v.run_pending()
    app._window_from_gui()
    assert (app.key_time, app.blend_in, app.blend_out) == pytest.approx((0.7, 0.2, 0.2))
    assert hand_drop(app) == pytest.approx(0.2, abs=1e-3)  # the course's key, re-made at 0.7
    dv, ov = app.deformed_player.view, app.original_player.view
    shift = dv.offset - ov.offset
    for t, moved in ((0.4, False), (0.6, True), (0.7, True), (1.0, False)):
        v.seek(t)
        d = np.abs(dv.positions - (ov.positions + shift)).max()
        assert (d > 1e-3) == moved, (t, d)
    # the strip shows the window as bands and the key as a tick
    rows = app.tracks()
    assert rows[1].keys == (pytest.approx(0.7),)
    assert rows[1].spans == (pytest.approx((0.5, 0.7)), pytest.approx((0.7, 0.9)))


def test_deformation_space_edits_the_key_pose_by_ik(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    v.press("space")
    assert app.editing and not v.playing and app.gizmo is not None
    assert app.deformed_player.local_time() == pytest.approx(app.key_time)
    np.testing.assert_allclose(app.gizmo.position, app.effector_position(), atol=1e-6)
    target = app.effector_position() + np.array([0.0, 0.15, 0.1])
    app.gizmo.on_change(target, app.gizmo.wxyz, "update")  # what a drag calls back
    got = app.effector_position()
    assert np.linalg.norm(got - target) < 2e-3  # IK brought the hand there
    dv = app.deformed_player.view
    j = app.effector
    assert np.linalg.norm(dv.positions[j] - target) < 2e-3  # and the deformed shows it
    before = app.key_posture
    v.tick(0.5)  # playing is off while editing: nothing moves
    assert app.key_posture is before
    # a click on a joint of the deformed character makes it the effector
    elbow = app.motion.skeleton.index("left_forearm")
    p = dv.positions[elbow]
    v.click(p + np.array([0.0, 0.0, 3.0]), (0.0, 0.0, -1.0))
    assert app.effector == elbow
    v.press("SPACE")  # back to playing
    assert not app.editing and v.playing and app.gizmo is None


def test_deformation_d_cycles_what_is_shown(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    dv, ov = app.deformed_player.view, app.original_player.view
    seen = []
    for _ in range(3):
        seen.append((app.show, dv._mesh_shown, ov._mesh_shown))
        v.press("D")
    assert seen == [("both", True, True), ("deformed", True, False), ("original", False, True)]
    assert app.show == "both"
    # side by side vs overlaid: the bodies' distance
    body = dv.body
    gap = abs(dv.positions[body, 0] - ov.positions[body, 0])
    app.set_layout("overlaid")
    v.seek(0.0)
    assert gap > 0.8 and abs(dv.positions[body, 0] - ov.positions[body, 0]) < 1e-9
    assert tuple(dv.colour) == (226, 132, 86)  # orange (the viewer's character colour)


def test_deformation_save_writes_a_bvh_that_loads(make_viewer, tmp_path):
    from animkit import load

    v = make_viewer()
    v.output_dir = str(tmp_path)  # an output folder given to the viewer: saved there
    v.switch_app("Motion deformation")
    app = v.app
    path = app.save()
    assert path == str(tmp_path / "punch_deformed.bvh")
    assert path in app.info.content
    back = load(path)
    d = app.deformed
    assert back.num_frames == d.num_frames and back.skeleton.names == d.skeleton.names
    np.testing.assert_allclose(back.joint_positions(), d.joint_positions(), atol=1e-4)
    assert app.save() == str(tmp_path / "punch_deformed_2.bvh")  # never overwrites
    # without a folder: a temporary one, named in the page
    v2 = make_viewer()
    v2.switch_app("Motion deformation")
    p2 = v2.app.save()
    assert "animkit-" in p2 and load(p2).num_frames == d.num_frames


# ---------------------------------------------------------------------- retargeting


def bone_angles(a, pairs_a, b, pairs_b) -> np.ndarray:
    """``(F, bones)`` angles (degrees) between the world directions of bones (joint -> child
    joint) in two motions, from their own joint positions."""

    def dirs(m, pairs):
        p = m.joint_positions()
        d = np.stack([p[:, m.skeleton.index(y)] - p[:, m.skeleton.index(x)] for x, y in pairs], 1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    cos = np.sum(dirs(a, pairs_a) * dirs(b, pairs_b), axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


UPPER = [
    ("left_upper_arm", "left_forearm"),
    ("left_forearm", "left_hand"),
    ("right_upper_arm", "right_forearm"),
    ("right_forearm", "right_hand"),
    ("spine", "chest"),
    ("neck", "head"),
]
LEGS = [("left_thigh", "left_shin"), ("left_shin", "left_foot"), ("right_shin", "right_foot")]


def test_retargeting_the_builtin_walk_onto_an_a_pose_mixamo_skeleton(make_viewer):
    from animkit.viewer.apps.retargeting import MIXAMO

    v = make_viewer()
    v.switch_app("Retargeting")
    app = v.app
    assert app.target_label == "made-up Mixamo A-pose" and app.target_entry is None
    # the guessed mapping: every built-in joint onto its Mixamo name (the table in the app)
    assert app.mapping == {k: f"mixamorig:{n}" for k, n in MIXAMO.items()}
    # the target rests in an A-pose (forearms 40 degrees below horizontal): yet its arms
    # point where the T-pose source's do, frame by frame
    rest = app.target.rest_positions()
    ua, fa = app.target.index("mixamorig:LeftArm"), app.target.index("mixamorig:LeftForeArm")
    d = rest[fa] - rest[ua]
    assert np.degrees(np.arctan2(-d[1], abs(d[0]))) == pytest.approx(40.0, abs=0.1)
    dst = lambda pairs: [(app.mapping[a], app.mapping[b]) for a, b in pairs]  # noqa: E731
    up = bone_angles(app.source, UPPER, app.result, dst(UPPER))
    assert up.max() < 0.5, up.max(axis=0)
    legs = bone_angles(app.source, LEGS, app.result, dst(LEGS))  # feet pinned by leg IK
    assert legs.mean() < 8.0 and legs.max() < 25.0, (legs.mean(), legs.max())
    # source and target walk side by side, left and right
    run(v, 0.5)
    xs = [p.view.positions[p.view.body, 0] for p in (app.source_player, app.target_player)]
    assert xs[0] < -0.4 and xs[1] > 0.4
    assert "Bone directions: mean error" in app.info.content
    assert "| mixamorig:LeftForeArm | left_forearm |" in app.table.content


def test_retargeting_mapping_edits_update_the_result(make_viewer):
    v = make_viewer()
    v.switch_app("Retargeting")
    app = v.app
    pair = [("left_forearm", "left_hand")]
    tgt = [("mixamorig:LeftForeArm", "mixamorig:LeftHand")]
    assert bone_angles(app.source, pair, app.result, tgt).max() < 0.5
    # as a user would: pick the target joint, then "not mapped" as its driver
    app.target_dd.value = "mixamorig:LeftForeArm"
    app._show_driver()
    assert app.source_dd.value == "left_forearm"
    app.source_dd.value = "(not mapped)"
    app._driver_from_gui()
    assert "left_forearm" not in app.mapping
    assert "| mixamorig:LeftForeArm | (not mapped) |" in app.table.content
    # the forearm now keeps its rest rotation: it no longer follows the source's elbow
    assert bone_angles(app.source, pair, app.result, tgt).max() > 5.0
    app.set_driver("mixamorig:LeftForeArm", "left_forearm")
    assert bone_angles(app.source, pair, app.result, tgt).max() < 0.5
    # a source joint drives one target joint: mapping it elsewhere moves it
    app.set_driver("mixamorig:RightForeArm", "left_forearm")
    assert app.mapping["left_forearm"] == "mixamorig:RightForeArm"
    assert "right_forearm" not in app.mapping
    v.press("G")  # guess again
    assert app.mapping["right_forearm"] == "mixamorig:RightForeArm"
    with pytest.raises(Exception, match="target joint"):
        app.set_driver("nope", None)


def test_retargeting_cmu_onto_the_builtin_humanoid(make_viewer, shared_data):
    v = make_viewer(["builtin:walk", shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"])
    v.switch_app("Retargeting")
    app = v.app
    sources, targets = app.choices()
    assert "01_01.bvh" in sources and "built-in humanoid" in targets
    app.choose("01_01.bvh", "built-in humanoid")
    assert app.source_entry.name == "01_01.bvh" and app.target_entry.character is not None
    assert app.target_player.view.meshes  # the built-in skin on the target
    m = app.mapping
    for a, b in (("LeftUpLeg", "left_thigh"), ("RightForeArm", "right_forearm"), ("Head", "head")):
        assert m[a] == b
    pa = [("LeftArm", "LeftForeArm"), ("LeftForeArm", "LeftHand"), ("RightUpLeg", "RightLeg")]
    ang = bone_angles(app.source, pa, app.result, [(m[a], m[b]) for a, b in pa])
    assert ang.mean() < 3.0 and ang.max() < 15.0, (ang.mean(), ang.max())
    run(v, 0.3)


def test_bad_requests_give_clear_errors(make_viewer):
    from animkit.errors import AnimkitError

    v = make_viewer()
    v.switch_app("Motion transition")
    tr = v.app
    with pytest.raises(AnimkitError, match=r"clip: expected 0\.\.2"):
        tr.queue(5)
    with pytest.raises(AnimkitError, match="mode: expected one of"):
        tr.set_mode("blend")
    v.switch_app("Motion deformation")
    de = v.app
    with pytest.raises(AnimkitError, match="key window: expected finite"):
        de.set_window(float("nan"), 0.2, 0.2)
    with pytest.raises(AnimkitError, match="show: expected one of"):
        de.set_show("everything")
    de.set_window(1.4, 5.0, 5.0)  # a window past the motion's ends is clamped to them
    assert de.window() == pytest.approx((0.0, 1.4, de.duration))
    v.switch_app("Retargeting")
    rt = v.app
    with pytest.raises(AnimkitError, match="source joint"):
        rt.set_driver("mixamorig:Head", "no_such_joint")


def test_deformation_of_a_loaded_file(make_viewer, shared_data):
    """A loaded Bandai walk (cm, a static joint_Root, Hand_R): the same course defaults."""
    from animkit import load

    name = "dataset-2_walk_normal_001.bvh"
    v = make_viewer(["builtin:walk", shared_data / LOCOMOTION / name])
    v.switch_app("Motion deformation")
    app = v.app
    assert app.source_name == "punch"
    app.source_dd.value = name  # as the dropdown would
    v.run_pending()
    app.set_source(app.source_dd.value)
    assert app.source_name == "dataset-2_walk_normal_001"
    assert app.motion.skeleton.names[app.effector] == "Hand_R"
    assert (app.key_time, app.blend_in, app.blend_out) == (0.80, 0.70, 0.50)
    assert hand_drop(app) == pytest.approx(0.2, abs=1e-3)
    dv = app.deformed_player.view
    v.seek(app.key_time)
    want = forward_kinematics(app.key_posture).positions * dv.scale + dv.offset
    np.testing.assert_allclose(dv.positions, want, atol=1e-6)
    back = load(app.save())
    np.testing.assert_allclose(
        back.joint_positions()[24], app.deformed.joint_positions()[24], atol=1e-3
    )  # cm: 10 um
    app.set_source("punch (built-in)")
    assert app.source_name == "punch" and app.key_posture.skeleton is app.motion.skeleton


def test_transition_stream_survives_app_switches(make_viewer):
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.press("2")
    run(v, 2.0)
    t, queued = app.time(), list(app.journal)
    v.switch_app("Motion playback")
    v.switch_app("Motion transition")  # the viewer seeks the app to the playback app's time
    assert v.app is app and app.journal == queued
    assert app.indices()[1] in (0, 1) and app.time() <= t + 1e-9


# ---------------------------------------------------------------------- the user trial's fixes


class FakeClient:
    """Stands for a browser: records the files offered as downloads."""

    def __init__(self) -> None:
        self.files: list[tuple[str, bytes]] = []

    def send_file_download(self, filename: str, content: bytes, **_kw) -> None:
        self.files.append((filename, content))


def test_deformation_save_never_writes_into_the_input_folder(make_viewer, shared_data, tmp_path):
    """``--dir`` is the user's data: the BVH goes into one output folder per viewer run, its
    full path is shown in the app's own controls and the browser gets it as a download."""
    import shutil
    import tempfile

    name = "dataset-1_walk_happy_002.bvh"
    shutil.copy(shared_data / LOCOMOTION / name, tmp_path / name)  # the input folder
    v = make_viewer(folder=tmp_path)
    v.open_file(name)
    v.switch_app("Motion deformation")
    app = v.app
    client = FakeClient()
    path = app.save(client)
    assert os.listdir(tmp_path) == [name]  # nothing written beside the user's data
    folder = os.path.dirname(path)
    assert os.path.basename(folder).startswith("animkit-")
    assert os.path.dirname(folder) == tempfile.gettempdir()
    assert path in app.info.content and "Saved" not in v.status.content
    with open(path, "rb") as f:
        assert client.files == [("punch_deformed.bvh", f.read())]
    app.set_source(name)
    p2 = app.save()
    assert os.path.dirname(p2) == folder  # one folder per viewer run
    assert os.listdir(tmp_path) == [name]
    shutil.rmtree(folder)


def test_deformation_bones_carry_the_colours(make_viewer, shared_data):
    """A loaded file is a bare skeleton: the deformed bones are orange, the original's white
    (what the page's colour words say), in the drawn line segments themselves."""
    from animkit.viewer.framework import BODY_RGB

    name = "dataset-2_walk_normal_001.bvh"
    v = make_viewer([shared_data / LOCOMOTION / name])
    v.switch_app("Motion deformation")
    app = v.app
    app.set_source(name)
    dv, ov = app.deformed_player.view, app.original_player.view
    assert dv.entry.character is None or not dv.meshes  # bare: only the bones show
    d = np.asarray(dv.bones_h.colors).reshape(-1, 3)
    o = np.asarray(ov.bones_h.colors).reshape(-1, 3)
    assert (d == BODY_RGB).all() and (o == (236, 236, 232)).all()
    assert "orange" in app.help and "white" in app.help


def test_deformation_loaded_file_controls_stay_in_the_app_box(make_viewer, shared_data):
    name = "dataset-2_walk_normal_001.bvh"
    v = make_viewer([shared_data / LOCOMOTION / name])
    v.switch_app("Motion deformation")
    app = v.app
    box = v.app_folder._impl.uuid
    app.set_source(name)  # rebuilt from a dropdown callback, outside switch_app
    for h in (app.source_dd, app.reset_btn, app.save_btn, app.info):
        assert h._impl.parent_container_id == box
    labels = [app.mode_btn.label, app.reset_btn.label, app.save_btn.label]
    assert max(len(s) for s in labels) <= 28, labels  # fits the medium control width


def test_deformation_gizmo_hidden_with_the_deformed_figure(make_viewer):
    v = make_viewer()
    v.switch_app("Motion deformation")
    app = v.app
    v.press("space")
    assert app.editing and app.gizmo.handle.visible
    app.set_show("original")
    assert not app.gizmo.handle.visible
    app.set_show("both")
    assert app.gizmo.handle.visible
    app.set_show("original")
    v.press("space")
    v.press("space")  # a gizmo made while the deformed figure is hidden starts hidden
    assert app.editing and not app.gizmo.handle.visible


def test_app_messages_stay_in_the_app_and_go_when_it_stops(make_viewer, tmp_path):
    v = make_viewer()
    v.output_dir = str(tmp_path)
    v.switch_app("Motion deformation")
    assert "builtin:walk" not in v.status.content  # not the file the app plays (the punch)
    app = v.app
    app.save()
    v.switch_app("Motion playback")
    assert "Saved" not in v.status.content and "deformed" not in v.status.content
    v.switch_app("Motion deformation")
    assert "Saved" not in app.info.content


def test_transition_shows_the_real_queue(make_viewer):
    """The "Queue" line is what plays next, in order (not a history), emptied as it plays,
    and starts empty for a fresh stream."""
    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    v.press("2")
    v.press("3")
    assert "Queue: **run (blue)** → **slow walk (red)**" in app.info.content
    for _ in range(600):  # until the run plays (at most 20 s)
        v.tick(FT, readout=False)
        if app.seq.current_index == 1:
            break
    assert app.seq.current_index == 1
    assert "Queue: **slow walk (red)**" in app.info.content and "run (blue)** →" not in (
        app.info.content
    )
    for _ in range(900):
        v.tick(FT, readout=False)
        if app.seq.current_index == 2:
            break
    assert "Queue: empty" in app.info.content
    v.press("R")  # a fresh stream
    assert "Queue: empty" in app.info.content and "Playing **walk (orange)**" in app.info.content


def test_transition_slider_spans_the_current_clip_and_colours_match(make_viewer):
    from animkit.viewer.apps.motion_transition import CLIP_RGB, _hex

    v = make_viewer()
    v.switch_app("Motion transition")
    app = v.app
    run(v, 12.0)  # several repeats of the walk
    v.refresh_readout()
    s = v.time_slider
    items = [x for x in app.seq.timeline() if x[1] <= app.time() + 1e-9]
    cur = max(items, key=lambda x: x[1])
    assert s.label == "Clip time (s)"
    assert s.min == pytest.approx(cur[1], abs=0.01) and s.min <= cur[1]
    assert s.max == pytest.approx(max(cur[2], app.time()), abs=0.01)
    assert s.max - s.min < 5.0 and s.min <= s.value <= s.max  # not the whole stream
    # the bars are the characters' colours: walk orange, run blue, slow walk red
    v.press("3")
    for _ in range(900):
        v.tick(FT, readout=False)
        if app.seq.current_index == 2 and app.seq.state != "transition":
            break
    rows = {t.name: t for t in app.tracks()}
    assert rows["next"].colour == _hex(CLIP_RGB[2]) == "#c8483a"
    assert tuple(app.view.colour) == CLIP_RGB[2] == app.view.bone_colour
    assert "bar colour = the clip's character colour" in app.info.content
    assert "dark bands" in app.info.content


def test_retargeting_foot_sliding_is_in_labelled_units(make_viewer):
    v = make_viewer()
    v.switch_app("Retargeting")
    text = v.app.info.content if hasattr(v.app, "info") else ""
    text = text or "\n".join(getattr(h, "content", "") for h in v.app._owned)
    assert "Foot sliding" in text and "cm/s" in text and "1.7 m tall" in text
