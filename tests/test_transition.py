"""Clips, connection, crossfade, transition search, inertialization and the Sequencer.

Oracles: scipy's Rotation/Slerp for headings, yaw transforms and blended rotations; a
brute-force double loop for the transition search; the closed-form spring/polynomial written
here; the input motion's own frame-to-frame change for junction bounds.
"""

from __future__ import annotations

import json
import math
import pickle
import time

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation, Slerp

from animkit import transition as T
from animkit.blending import gait_key_times
from animkit.body import body_root
from animkit.contacts import foot_sliding
from animkit.data import builtin_motion
from animkit.errors import MotionError, ParseError
from animkit.io import load_motion, save
from animkit.kinematics import forward_kinematics
from animkit.motion import Motion
from animkit.trajectory import forward_axis

BANDAI = "bvh/bandai_namco/locomotion/"


@pytest.fixture(scope="module")
def walk():
    return builtin_motion("walk")


@pytest.fixture(scope="module")
def run():
    return builtin_motion("run")


@pytest.fixture(scope="module")
def bandai(shared_data):
    names = ("dataset-2_walk_normal_001", "dataset-1_walk_happy_002", "dataset-2_walk_normal_003")
    return [load_motion(shared_data / BANDAI / f"{n}.bvh") for n in names]


def _xyzw(q):
    return np.asarray(q)[..., [1, 2, 3, 0]]


def _body_heading(m, frames, fwd=None):
    """Heading (radians about +Y from +Z) of the body segment, by scipy."""
    body = body_root(m)
    fwd = np.array(forward_axis(m) if fwd is None else fwd)
    r = forward_kinematics(m).rotations[frames, body]
    r = r / np.linalg.norm(r, axis=-2, keepdims=True)
    d = Rotation.from_matrix(r).apply(fwd)
    return np.arctan2(d[..., 0], d[..., 2])


def _body_ground(m, frames):
    p = np.array(m.joint_positions()[frames, body_root(m)])
    p[..., 1] = 0.0
    return p


def _max_step(m):
    p = m.joint_positions()
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1)


def _yaw_place(pos, theta, g_from, g_to):
    """Positions (F, J, 3) turned by theta about +Y around g_from, moved to g_to (scipy)."""
    r = Rotation.from_rotvec([0.0, theta, 0.0])
    return r.apply((pos - g_from).reshape(-1, 3)).reshape(pos.shape) + g_to


def _walk_clip(m):
    k = gait_key_times([m])[0]
    return T.Clip(m, begin=k[0], blend_in=k[1], blend_out=k[2], end=k[4], key_times=k[:5])


# ------------------------------------------------------------------------------------------
# Clip
# ------------------------------------------------------------------------------------------


def test_clip_defaults_and_fields(walk):
    c = T.Clip(walk)
    d = walk.duration
    assert c.begin == 0 and c.end == pytest.approx(d)
    assert c.blend_in == pytest.approx(0.25 * d) and c.blend_out == pytest.approx(0.75 * d)
    assert c.duration == pytest.approx(d)
    seg = T.Clip(walk, begin=10 * walk.frame_time, end=40 * walk.frame_time).segment()
    assert len(seg) == 31
    np.testing.assert_allclose(seg.rotations, walk.rotations[10:41], atol=1e-12)
    np.testing.assert_allclose(seg.root_positions, walk.root_positions[10:41], atol=1e-12)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"begin": -0.1}, "begin"),
        ({"end": 99.0}, "end"),
        ({"begin": 1.0, "end": 0.5}, "end"),
        ({"blend_in": 1.5, "blend_out": 1.0}, "blend_in"),
        ({"blend_out": 5.0}, "blend_out"),
        ({"begin": float("nan")}, "begin"),
        ({"blend_in": float("inf")}, "blend_in"),
        ({"key_times": [0.5, float("nan")]}, "key_times"),
        ({"key_times": [3.0]}, "key_times"),
    ],
)
def test_clip_bad_intervals(walk, kw, field):
    with pytest.raises(MotionError, match=field):
        T.Clip(walk, **kw)


def test_clip_from_gait_bandai(bandai):
    for m in bandai:
        k = gait_key_times([m])[0]
        c = T.Clip.from_gait(m)  # from a right heel strike
        i = int(np.searchsorted(k, c.begin - 1e-9))
        assert i in (0, 1) and c.begin == k[i]
        assert (c.blend_in, c.blend_out, c.end) == (k[i + 1], k[i + 2], k[i + 4])
        np.testing.assert_array_equal(c.key_times, k[i : i + 5])
        # independent check of the side: at a heel strike the striking foot is the front one
        fr = round(c.begin / m.frame_time)
        p = m.joint_positions()[fr]
        h = _body_heading(m, fr)
        fwd = np.array([np.sin(h), 0.0, np.cos(h)])
        sk = m.skeleton
        ahead = (p[sk.index("Foot_R")] - p[sk.index("Foot_L")]) @ fwd
        assert ahead > 0.1 * sk.height()
        left = T.Clip.from_gait(m, side="left")
        assert left.begin in k and left.begin != c.begin
        fl = round(left.begin / m.frame_time)
        pl = m.joint_positions()[fl]
        hl = _body_heading(m, fl)
        fwd_l = np.array([np.sin(hl), 0.0, np.cos(hl)])
        assert (pl[sk.index("Foot_L")] - pl[sk.index("Foot_R")]) @ fwd_l > 0.1 * sk.height()
    with pytest.raises(MotionError, match="heel"):
        T.Clip.from_gait(builtin_motion("walk"))  # 2.2 s: four strikes only
    with pytest.raises(MotionError, match="side"):
        T.Clip.from_gait(bandai[0], side="middle")


def test_clip_save_load(tmp_path, walk):
    path = tmp_path / "walk.bvh"
    save(walk, path)
    c = T.Clip(walk, begin=0.1, end=2.0, blend_in=0.5, blend_out=1.5, key_times=[0.5, 1.0])
    jp = c.save(path)
    assert jp == tmp_path / "walk.clip.json"
    data = json.loads(jp.read_text())
    assert data["motion"] == "walk.bvh" and data["blend_out"] == 1.5
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".") or "tmp" in p.name]
    back = T.load_clip(jp)  # loads walk.bvh named in the JSON
    assert (back.begin, back.end, back.blend_in, back.blend_out) == (0.1, 2.0, 0.5, 1.5)
    np.testing.assert_array_equal(back.key_times, [0.5, 1.0])
    assert len(back.motion) == len(walk)
    again = T.Clip.load(path, walk)  # the motion path finds the JSON beside it
    assert again.motion is walk and again.blend_in == 0.5


@pytest.mark.parametrize(
    "text, field",
    [
        ('{"begin": "x"}', "begin"),
        ('{"end": 1e999}', None),  # json gives inf
        ('{"key_times": [1, "a"]}', "key_times"),
        ('{"format": "other"}', "format"),
        ("[1, 2]", None),
        ('{"begin": 0.1,', None),
        ('{"begin": 0.1}', "motion"),  # no motion given nor named
    ],
)
def test_clip_bad_json(tmp_path, text, field):
    p = tmp_path / "bad.clip.json"
    p.write_text(text)
    with pytest.raises(ParseError) as ei:
        T.load_clip(p)
    assert str(p) in str(ei.value)
    if field is not None:
        assert ei.value.field == field
    with pytest.raises(ParseError, match="no such"):
        T.load_clip(tmp_path / "missing.clip.json")


def test_clip_json_times_out_of_range(tmp_path, walk):
    p = tmp_path / "w.clip.json"
    p.write_text('{"begin": 0.0, "end": 50.0}')
    with pytest.raises(MotionError, match="end"):
        T.Clip.load(p, walk)


# ------------------------------------------------------------------------------------------
# connect
# ------------------------------------------------------------------------------------------


def test_connect_facing_against_scipy(walk, run):
    a, b = walk, run
    m = T.connect(a, b, align="facing")
    na = len(a)
    assert len(m) == na + len(b) - 1 and m.frame_time == a.frame_time
    np.testing.assert_array_equal(m.rotations[: na - 1], a.rotations[:-1])
    # b part = b's world joints turned about +Y by the heading difference (scipy) and moved
    theta = _body_heading(a, -1) - _body_heading(b, 0)
    exp = _yaw_place(b.joint_positions(), theta, _body_ground(b, 0), _body_ground(a, -1))
    np.testing.assert_allclose(m.joint_positions()[na - 1 :], exp, atol=1e-9)
    h = _body_heading(m, na - 1, forward_axis(b))
    assert h == pytest.approx(_body_heading(a, -1), abs=1e-9)


def test_connect_bandai_moves_body_not_ground_joint(bandai):
    a, b = T.Clip.from_gait(bandai[0]), T.Clip.from_gait(bandai[1])
    m = T.connect(a, b, align="facing")
    sa = a.segment()
    sb = b.segment().replace(skeleton=sa.skeleton)  # b's poses on a's skeleton (offsets)
    na = len(sa)
    pos = m.joint_positions()
    # joint_Root stays on the ground at the origin, Hips (the body) carries the placement
    assert body_root(bandai[0]) == 1
    np.testing.assert_allclose(pos[:, 0], 0.0, atol=1e-9)
    # headings by each file's own forward axis (estimated over the whole motion)
    theta = _body_heading(sa, -1, forward_axis(bandai[0])) - _body_heading(
        sb, 0, forward_axis(bandai[1])
    )
    exp = _yaw_place(sb.joint_positions(), theta, _body_ground(sb, 0), _body_ground(sa, -1))
    np.testing.assert_allclose(pos[na - 1 :, 1:], exp[:, 1:], atol=1e-6)
    assert _body_ground(m, na - 1) == pytest.approx(_body_ground(sa, -1), abs=1e-6)
    # the ground joint and every joint below the body keep b's own rotations
    keep = [j for j in range(len(sa.skeleton)) if j != 1]
    np.testing.assert_array_equal(m.rotations[na - 1 :, keep], sb.rotations[:, keep])


@pytest.mark.parametrize("align", ["facing", "root", "segment:Foot_R", "foot"])
def test_connect_junction_bound(bandai, align):
    """No position jump at the junction beyond 2x the inputs' own largest frame step."""
    c = _walk_clip(bandai[0])
    ref = _max_step(c.segment()).max()
    m = T.connect(c, c, align=align)
    n = len(c.segment())
    jump = _max_step(m)[n - 3 : n + 1].max()
    assert jump <= 2.0 * ref, (jump, ref)
    # velocity: the change of step at the junction within 2x the input's largest change
    acc_ref = np.abs(np.diff(_max_step(c.segment()))).max()
    acc = np.abs(np.diff(_max_step(m)[n - 4 : n + 2])).max()
    assert acc <= 2.0 * acc_ref


def test_connect_segment_keeps_planted_foot(walk):
    m = T.connect(walk, walk, align="segment:left_foot")
    k = walk.skeleton.index("left_foot")
    n = len(walk)
    p = m.joint_positions()
    np.testing.assert_allclose(
        p[n - 1, k, [0, 2]], walk.joint_positions()[-1, k, [0, 2]], atol=1e-9
    )


def test_connect_root_full_frame(walk, run):
    m = T.connect(walk, run, align="root")
    n = len(walk)
    ra = Rotation.from_matrix(forward_kinematics(walk).rotations[-1, 0])
    rm = Rotation.from_matrix(forward_kinematics(m).rotations[n - 1, 0])
    assert (ra.inv() * rm).magnitude() < 1e-9
    np.testing.assert_allclose(m.root_positions[n - 1], walk.root_positions[-1], atol=1e-9)


def test_connect_none_and_resample(walk):
    b60 = builtin_motion("run", fps=60.0)
    m = T.connect(walk, b60, align="none")
    assert m.fps == pytest.approx(30.0)
    assert len(m) == len(walk) + T._grid_count(b60.duration, walk.frame_time) - 1
    np.testing.assert_allclose(m.rotations[len(walk) - 1 :], b60.rotations[::2], atol=1e-9)


def test_connect_bad_input(walk, bandai):
    with pytest.raises(MotionError, match="different skeletons"):
        T.connect(walk, bandai[0])
    with pytest.raises(MotionError, match="align"):
        T.connect(walk, walk, align="sideways")
    with pytest.raises(MotionError, match="Nope"):
        T.connect(walk, walk, align="segment:Nope")
    with pytest.raises(MotionError, match="Motion or"):
        T.connect(walk, "walk.bvh")


# ------------------------------------------------------------------------------------------
# crossfade
# ------------------------------------------------------------------------------------------


def test_crossfade_windows_and_slerp(walk, run):
    ft = walk.frame_time
    a = T.Clip(walk, begin=3 * ft, end=60 * ft, blend_in=20 * ft, blend_out=48 * ft)
    b = T.Clip(run, begin=2 * ft, end=30 * ft, blend_in=10 * ft, blend_out=20 * ft)
    m = T.crossfade(a, b)
    lead, span = 45, 8  # frames: a's blend-out start after begin; min(12, 8) overlap frames
    assert len(m) == lead + 28 + 1
    # before the overlap: a's frames exactly
    np.testing.assert_array_equal(m.rotations[:lead], walk.rotations[3 : 3 + lead])
    # after it: b's frames placed by one yaw transform (scipy)
    theta = _body_heading(walk, 48) - _body_heading(run, 2)
    pos_b = run.joint_positions()[2:31]
    exp_b = _yaw_place(pos_b, theta, _body_ground(run, 2), _body_ground(walk, 48))
    np.testing.assert_allclose(m.joint_positions()[lead + span :], exp_b[span:], atol=1e-9)
    # only the body's frame moved: every other joint's rotation is b's own, bit for bit
    np.testing.assert_array_equal(m.rotations[lead + span :, 1:], run.rotations[2 + span : 31, 1:])
    # inside: per-joint slerp (scipy) with weight 3s^2 - 2s^3
    k = 3
    s = k / span
    w = 3 * s * s - 2 * s**3
    place = T.connect(T.Clip(run, begin=2 * ft, end=30 * ft), run, align="none")  # b itself
    qa = walk.rotations[48 + k]
    # b's rotation at that frame after the placement: take it from a frame after the fade
    # placed by the same yaw: non-root joints are unchanged, the root turned by theta
    qb = np.array(place.rotations[k])
    qb[0] = (Rotation.from_rotvec([0, theta, 0]) * Rotation.from_quat(_xyzw(qb[0]))).as_quat()[
        [3, 0, 1, 2]
    ]
    for j in range(len(walk.skeleton)):
        rots = Rotation.from_quat(np.stack([_xyzw(qa[j]), _xyzw(qb[j])]))
        exp = Slerp([0, 1], rots)([w]).as_quat()[0]
        got = _xyzw(m.rotations[lead + k, j])
        assert min(np.abs(exp - got).max(), np.abs(exp + got).max()) < 1e-9


def test_crossfade_without_overlap_is_a_connection(walk, run):
    m = T.crossfade(T.Clip(walk, blend_out=1.0), T.Clip(run, blend_in=0.0))
    ref = T.connect(T.Clip(walk, end=1.0), run)
    np.testing.assert_array_equal(m.rotations, ref.rotations)
    np.testing.assert_array_equal(m.root_positions, ref.root_positions)


def test_crossfade_motions_default_duration(walk, run):
    m = T.crossfade(walk, run)
    n_fade = round(0.3 / walk.frame_time)
    n_a = len(walk) - 1 - n_fade  # a's frames before its last 0.3 s
    assert len(m) == n_a + len(run)
    np.testing.assert_array_equal(m.rotations[:n_a], walk.rotations[:n_a])


@pytest.mark.parametrize("method", ["crossfade", "inertialize"])
def test_transition_junction_bound_bandai(bandai, method):
    a, b = T.Clip.from_gait(bandai[0]), T.Clip.from_gait(bandai[2])
    m = getattr(T, method)(a, b)
    ref = max(_max_step(a.segment()).max(), _max_step(b.segment()).max())
    assert _max_step(m).max() <= 2.0 * ref


def test_crossfade_bad_input(walk, bandai):
    with pytest.raises(MotionError, match="different skeletons"):
        T.crossfade(walk, bandai[0])
    with pytest.raises(MotionError, match="duration"):
        T.crossfade(walk, walk, duration=float("nan"))
    with pytest.raises(MotionError, match="duration"):
        T.crossfade(walk, walk, duration=-1.0)
    with pytest.raises(MotionError, match="duration"):
        T.crossfade(T.Clip(walk), T.Clip(walk), duration=5.0)


# ------------------------------------------------------------------------------------------
# find_transition
# ------------------------------------------------------------------------------------------


def _body_points(m):
    """World positions (F, P, 3) of the body joint, every joint with it among its ancestors
    (found by walking up the parents) and the end sites on those joints."""
    sk = m.skeleton
    body = body_root(m)

    def under(j):
        while j >= 0:
            if j == body:
                return True
            j = int(sk.parents[j])
        return False

    joints = [j for j in range(len(sk)) if under(j)]
    sites = [e for e, j in enumerate(sk.end_site_parents) if int(j) in joints]
    pos = m.joint_positions()[:, joints]
    if sites:
        pos = np.concatenate([pos, m.end_site_positions()[:, sites]], axis=1)
    return pos


def _features_bruteforce(m):
    """Per-frame features written out with scipy: the body's points (joints from the body
    joint down and their end sites, nothing above the body) relative to the body's ground
    point, turned by minus its heading, and world velocities turned the same way."""
    pos = _body_points(m)
    h = _body_heading(m, slice(None))
    g = _body_ground(m, slice(None))
    vel = np.gradient(pos, m.frame_time, axis=0)
    out = []
    for i in range(len(m)):
        r = Rotation.from_rotvec([0, -h[i], 0])
        lp = r.apply(pos[i] - g[i])
        lv = r.apply(vel[i]) * 0.1
        out.append(np.concatenate([lp.ravel(), lv.ravel()]) / m.skeleton.height())
    return np.array(out)


def test_find_transition_bruteforce(bandai):
    a = bandai[0][40:80]
    b = bandai[1][30:75]
    w = 4
    fa, fb = _features_bruteforce(a), _features_bruteforce(b)
    best = (None, None, np.inf)
    for i in range(len(a) - w + 1):
        for j in range(len(b) - w + 1):
            c = sum(((fa[i + k] - fb[j + k]) ** 2).sum() for k in range(w)) / w
            if c < best[2]:
                best = (i, j, c)
    got = T.find_transition(a, b, window=(w - 1) * a.frame_time)
    assert got[:2] == best[:2]
    assert got[2] == pytest.approx(best[2], rel=1e-6)


def test_find_transition_shifted(bandai, walk):
    m = bandai[0]
    i, j, c = T.find_transition(m, m[37:])
    assert i - j == 37 and c < 1e-6  # not 0: one-sided velocities at b's first frame
    # invariant under a turn about +Y and a move on the ground (built-in: body is joint 0)
    q = Rotation.from_rotvec([0, 0.7, 0])
    rot = np.array(walk.rotations)
    rot[:, 0] = (q * Rotation.from_quat(_xyzw(rot[:, 0]))).as_quat()[:, [3, 0, 1, 2]]
    shifted = q.apply(np.array(walk.root_positions)) + np.array([3.0, 0.0, -2.0])
    moved = walk.replace(rotations=rot, root_positions=shifted)
    _, _, c2 = T.find_transition(walk, moved[10:])
    assert c2 < 1e-10


def _moved_rigidly(m, deg, shift):
    """m with the body (Bandai's Hips, under the static joint_Root) turned ``deg`` about +Y
    and shifted: scipy on the Hips' local rotation and translation (the root is identity)."""
    body = body_root(m)
    assert body == 1 and np.allclose(m.rotations[:, 0], [1, 0, 0, 0])
    q = Rotation.from_rotvec([0.0, math.radians(deg), 0.0])
    rot = np.array(m.rotations)
    rot[:, body] = (q * Rotation.from_quat(_xyzw(rot[:, body]))).as_quat()[:, [3, 0, 1, 2]]
    tr = np.array(m.translations)
    root = np.asarray(m.root_positions)  # joint_Root's world position (its rotation: identity)
    tr[:, body] = q.apply(tr[:, body] + root) + shift - root
    return m.replace(rotations=rot, translations=tr)


def test_find_transition_rigid_motion_invariance_bandai(bandai, shared_data):
    m = bandai[0]
    moved = _moved_rigidly(m, 70.0, np.array([300.0, 0.0, -50.0]))
    p, p2 = m.joint_positions()[:, 1:], moved.joint_positions()[:, 1:]
    ref = Rotation.from_rotvec([0.0, math.radians(70.0), 0.0]).apply(p.reshape(-1, 3))
    assert np.abs(p2.reshape(-1, 3) - ref - [300.0, 0.0, -50.0]).max() < 1e-6  # rigid indeed
    i, j, c = T.find_transition(m, moved)
    assert i == j and c < 1e-12  # the same pose wherever the body stands
    i2, j2, c2 = T.find_transition(m, moved[37:])
    assert i2 - j2 == 37 and c2 < 1e-6
    # a real pair (walk vs turn-left): the brute-force minimum over all pairs of the
    # body-only features (the old features, with joint_Root, picked (162, 128), cost 1.2)
    turn = load_motion(shared_data / BANDAI / "dataset-2_walk-turn-left_normal_003.bvh")
    fa, fb = _features_bruteforce(m), _features_bruteforce(turn)
    w = round(0.2 / m.frame_time) + 1
    na, nb = len(fa) - w + 1, len(fb) - w + 1
    d = ((fa[:, None] - fb[None]) ** 2).sum(-1)
    cost = sum(d[k : k + na, k : k + nb] for k in range(w)) / w
    bi, bj = np.unravel_index(np.argmin(cost), cost.shape)
    got = T.find_transition(m, turn)
    assert got[:2] == (bi, bj) and got[2] == pytest.approx(cost[bi, bj], rel=1e-6)
    assert got[2] < 0.05


def test_find_transition_blocks_equal_unblocked(bandai):
    a, b = bandai[0][:90], bandai[1][:70]
    full = T.find_transition(a, b, block_rows=10**6)
    for blk in (1, 3, 7):
        assert T.find_transition(a, b, block_rows=blk) == full
    with pytest.raises(MotionError, match="block_rows"):
        T.find_transition(a, b, block_rows=0)


def test_find_transition_clip_range_and_frame_rates(bandai):
    m = bandai[0]
    ft = m.frame_time
    c = T.Clip(m, begin=100 * ft, end=200 * ft)
    i, j, cost = T.find_transition(c, m[40:])
    assert 100 <= i <= 200 - 6 and i - j == 40 and cost < 1e-6  # indices of m's frames
    b60 = m[40:].sample(np.arange(2 * (len(m) - 41) + 1) * ft / 2)  # the same at 60 fps
    i, j, _ = T.find_transition(m, b60)
    assert abs((i - 40) - j / 2) <= 1  # j counts b's own (60 fps) frames


def test_find_transition_bad_input(walk, bandai):
    with pytest.raises(MotionError, match="different skeletons"):
        T.find_transition(walk, bandai[0])
    with pytest.raises(MotionError, match="window"):
        T.find_transition(walk, walk, window=float("nan"))
    with pytest.raises(MotionError, match="window"):
        T.find_transition(walk[:5], walk, window=1.0)


# ------------------------------------------------------------------------------------------
# inertialization
# ------------------------------------------------------------------------------------------


def _offsets(m, ref, k0):
    """Rotation angle offsets (F, J) and root offsets (F,) of m against ref from frame k0."""
    ra = Rotation.from_quat(_xyzw(m.rotations[k0:]).reshape(-1, 4))
    rb = Rotation.from_quat(_xyzw(ref.rotations[k0:]).reshape(-1, 4))
    ang = (ra * rb.inv()).magnitude().reshape(len(m) - k0, -1)
    dp = np.linalg.norm(m.root_positions[k0:] - ref.root_positions[k0:], axis=-1)
    return ang, dp


def test_inertialize_spring_decay(walk, run):
    hl = 0.1
    a = T.Clip(walk, blend_out=1.0)
    m = T.inertialize(a, run, halflife=hl)
    ref = T.connect(T.Clip(walk, end=1.0), run)  # b placed where a is at 1.0 s, no offset
    k0 = round(1.0 / walk.frame_time)
    assert len(ref) == len(m)
    np.testing.assert_array_equal(m.rotations[:k0], walk.rotations[:k0])
    # the switch frame is a's pose there
    np.testing.assert_allclose(m.joint_positions()[k0], walk.joint_positions()[k0], atol=1e-9)
    ang, _ = _offsets(m, ref, k0)
    x0 = ang[0].max()
    assert x0 > 1e-3
    # the analytic bound: |x(t)| <= (|x0| + (|v0| + y |x0|) t) e^{-y t}; v0 from a and b here
    y = 2 * math.log(2) / hl
    ft = walk.frame_time
    v0 = np.abs(ang[1] - ang[0]).max() / ft + 2.0 * x0 * y  # a generous rate bound

    def bound(t):
        return (x0 + (v0 + y * x0) * t) * math.exp(-y * t) - 0.01 * x0

    t1 = brentq(bound, 1.0 / y, 50 * hl)
    t = np.arange(len(ang)) * ft
    assert ang[t >= t1].max() <= 0.01 * x0
    # and the no-rate settle time helper agrees with (1 + u) e^{-u} = 0.01
    u = brentq(lambda u: (1 + u) * math.exp(-u) - 0.01, 1.0, 20.0)
    assert T.spring_settle_time(hl) == pytest.approx(u / y, rel=1e-9)


def test_spring_and_polynomial_formulas():
    hl, x0, v0 = 0.2, 0.7, -1.3
    y = 2 * math.log(2) / hl
    t = np.linspace(0, 1, 11)
    np.testing.assert_allclose(
        T.spring_decay(x0, v0, t, hl), (x0 + (v0 + y * x0) * t) * np.exp(-y * t), rtol=1e-12
    )
    # quintic: values and derivatives by finite differences at both ends
    d = 0.4
    eps = 1e-6
    f = lambda tt: T.polynomial_decay(x0, v0, tt, d)  # noqa: E731
    assert f(0.0) == pytest.approx(x0)
    assert (f(eps) - f(0.0)) / eps == pytest.approx(v0, rel=1e-4)
    assert abs(f(d - 1e-9)) < 1e-9 and f(d + 0.1) == 0.0
    assert abs((f(d - 1e-9) - f(d - 1e-4 - 1e-9)) / 1e-4) < 1e-3
    # the quintic through Bollo's six conditions, solved here as a linear system
    a0 = (-8 * v0 * d - 20 * x0) / d**2
    rows = [
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 2, 0, 0, 0],
        [d**k for k in range(6)],
        [k * d ** (k - 1) if k else 0 for k in range(6)],
        [k * (k - 1) * d ** (k - 2) if k > 1 else 0 for k in range(6)],
    ]
    c = np.linalg.solve(np.array(rows, dtype=float), [x0, v0, a0, 0, 0, 0])
    tt = np.linspace(0, d, 9)
    np.testing.assert_allclose(f(tt[:-1]), np.polyval(c[::-1], tt[:-1]), atol=1e-12)


@pytest.mark.parametrize("method", ["polynomial", "dead_blending"])
def test_inertialize_reaches_b_at_duration(walk, run, method):
    a = T.Clip(walk, blend_out=1.0)
    m = T.inertialize(a, run, method=method, duration=0.3)
    ref = T.connect(T.Clip(walk, end=1.0), run)
    k0 = round(1.0 / walk.frame_time)
    kd = k0 + round(0.3 / walk.frame_time)
    np.testing.assert_allclose(m.rotations[kd:], ref.rotations[kd:], atol=1e-9)
    np.testing.assert_allclose(m.joint_positions()[k0], walk.joint_positions()[k0], atol=1e-9)


@pytest.mark.parametrize("method", ["spring", "polynomial", "dead_blending"])
def test_inertialize_velocity_continuity(bandai, method):
    a, b = T.Clip.from_gait(bandai[0]), T.Clip.from_gait(bandai[1])
    m = T.inertialize(a, b, method=method)
    k0 = round((a.blend_out - a.begin) / bandai[0].frame_time)
    p = m.joint_positions()
    src = a.segment().joint_positions()
    np.testing.assert_allclose(p[k0], src[k0], atol=1e-6)
    v_in = p[k0] - p[k0 - 1]
    v_out = p[k0 + 1] - p[k0]
    ref = _max_step(a.segment()).max()
    acc_ref = np.linalg.norm(np.diff(src, 2, axis=0), axis=-1).max()
    assert np.linalg.norm(v_out - v_in, axis=-1).max() <= 2.0 * acc_ref
    assert _max_step(m).max() <= 2.0 * ref


def test_inertialize_bad_input(walk, bandai):
    with pytest.raises(MotionError, match="different skeletons"):
        T.inertialize(walk, bandai[0])
    with pytest.raises(MotionError, match="at"):
        T.inertialize(walk, walk, at=float("nan"))
    with pytest.raises(MotionError, match="outside"):
        T.inertialize(walk, walk, at=10.0)
    with pytest.raises(MotionError, match="halflife"):
        T.inertialize(walk, walk, halflife=0.0)
    with pytest.raises(MotionError, match="method"):
        T.inertialize(walk, walk, method="linear")


# ------------------------------------------------------------------------------------------
# Sequencer
# ------------------------------------------------------------------------------------------


def _clips(walk, run):
    ft = walk.frame_time
    a = T.Clip(walk, begin=0, end=60 * ft, blend_in=15 * ft, blend_out=45 * ft)
    b = T.Clip(run, begin=0, end=run.duration, blend_in=6 * ft, blend_out=run.duration - 9 * ft)
    return [a, b]


def test_sequencer_states_queue_next_repeat(walk, run):
    clips = _clips(walk, run)
    s = T.Sequencer(clips)
    ft = walk.frame_time
    assert (s.state, s.current_index, s.pending, s.previous, s.weight) == (
        "previous",
        0,
        None,
        None,
        0.0,
    )
    s.step(44 * ft)
    assert s.state == "previous"
    s.step(2 * ft)  # past the blend-out start: nothing queued, the walk repeats
    assert s.state == "transition" and s.current_index == 0 and s.previous is clips[0]
    assert 0.0 < s.weight < 1.0
    assert s.clip_time == pytest.approx(ft)
    s.step(15 * ft)
    assert s.state == "next" and s.weight == 1.0
    assert s.next() == 1 and s.pending is clips[1]
    tl = s.timeline()
    assert [e[0] for e in tl] == [0, 0, 1]
    assert tl[-1][1] == pytest.approx(tl[-2][4])  # next begins at the current's blend-out
    s.step((45 - 16) * ft + 1e-9)
    assert s.state == "transition" and s.current_index == 1 and s.pending is None
    assert s.time == pytest.approx(90 * ft + 1e-9)


def test_sequencer_matches_crossfade(walk, run):
    clips = _clips(walk, run)
    s = T.Sequencer(clips)
    s.queue(1)
    ref = T.crossfade(clips[0], clips[1])
    ft = walk.frame_time
    n = 45 + round((clips[1].blend_out - clips[1].begin) / ft)  # b's own switch after that
    got = [s.step(0.0 if k == 0 else ft).joint_positions() for k in range(n)]
    np.testing.assert_allclose(np.array(got), ref.joint_positions()[:n], atol=1e-6)


def test_sequencer_connection_and_inertialization(walk, run):
    clips = _clips(walk, run)
    s = T.Sequencer(clips, mode="connection")
    s.queue(1)
    ref = T.connect(clips[0], clips[1])
    ft = walk.frame_time
    got = [s.step(0.0 if k == 0 else ft).joint_positions() for k in range(len(ref))]
    np.testing.assert_allclose(np.array(got), ref.joint_positions(), atol=1e-6)
    assert s.state == "next" and s.current_index == 1
    s2 = T.Sequencer(clips, mode="inertialization")
    s2.queue(1)
    ref2 = T.inertialize(clips[0], clips[1])
    n = 45 + round((clips[1].blend_out - clips[1].begin) / ft)
    got2 = [s2.step(0.0 if k == 0 else ft).joint_positions() for k in range(n)]
    np.testing.assert_allclose(np.array(got2), ref2.joint_positions()[:n], atol=1e-6)


def test_sequencer_bandai_walk_carries_on(bandai):
    clips = [T.Clip.from_gait(m) for m in bandai]
    s = T.Sequencer(clips, align="segment:Foot_R")
    ft = bandai[0].frame_time
    s.next()
    s.next()
    pos = np.array([s.step(ft).joint_positions() for _ in range(int(8.0 / ft))])
    ref = max(_max_step(c.segment()).max() for c in clips)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max()
    assert step <= 2.0 * ref
    g = pos[:, 1, [0, 2]]
    assert np.linalg.norm(g[-1] - g[0]) > 300.0  # about 8 s of walking, in cm


@pytest.mark.parametrize("mode", ["transition", "connection", "inertialization"])
def test_sequencer_builtin_walk_repeats_seamlessly(walk, mode):
    """The looping built-in walk, repeated by the stream: no jump, no added foot sliding."""
    c = T.Clip.from_gait(T.connect(walk, walk))
    s = T.Sequencer([c], mode=mode)
    ft = walk.frame_time
    poses = [s.step(0.0 if k == 0 else ft) for k in range(int(6.0 / ft))]
    m = Motion(walk.skeleton, [p.rotations for p in poses], [p.root_position for p in poses], ft)
    assert _max_step(m).max() <= 1.05 * _max_step(walk).max()
    assert foot_sliding(m) <= 1.05 * foot_sliding(walk)
    assert s.current_index == 0 and s.previous is c


def test_different_skeletons_builtin(walk, run):
    """Without shared data: a renamed joint is another skeleton for every operation."""
    other = run.replace(skeleton=run.skeleton.renamed({"left_foot": "LeftFoot"}))
    for fn in (T.connect, T.crossfade, T.inertialize, T.find_transition):
        with pytest.raises(MotionError, match="different skeletons"):
            fn(walk, other)
    with pytest.raises(MotionError, match="different skeletons"):
        T.Sequencer([walk, other])


def test_pickles_for_worker_processes(walk, run):
    c = T.Clip(walk, blend_in=0.5, blend_out=1.5, key_times=[1.0])
    c2 = pickle.loads(pickle.dumps(c))
    assert (c2.begin, c2.end, c2.blend_in, c2.blend_out) == (c.begin, c.end, 0.5, 1.5)
    np.testing.assert_array_equal(T.crossfade(c2, run).rotations, T.crossfade(c, run).rotations)
    s = T.Sequencer(_clips(walk, run))
    s.step(0.5)
    s2 = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(s2.step(1.0).rotations, s.step(1.0).rotations)


def test_sequencer_bad_input(walk, run, bandai):
    with pytest.raises(MotionError, match="different skeletons"):
        T.Sequencer([walk, bandai[0]])
    with pytest.raises(MotionError, match="mode"):
        T.Sequencer([walk], mode="fade")
    s = T.Sequencer(_clips(walk, run))
    with pytest.raises(MotionError, match="queue index"):
        s.queue(5)
    with pytest.raises(MotionError, match="dt"):
        s.step(float("nan"))
    with pytest.raises(MotionError, match="dt"):
        s.step(-0.1)


@pytest.mark.parametrize(
    "mode, align",
    [("transition", "facing"), ("inertialization", "root"), ("connection", "segment:left_foot")],
)
def test_sequencer_long_step_skips_repeats(walk, run, mode, align):
    """One long step equals the same time in small steps (each repeat switched one by one:
    the oracle), and a huge step is fast (the old loop: ~6 s for step(1e6), every later
    step as slow)."""
    clips = _clips(walk, run)
    s_long = T.Sequencer(clips, mode=mode, align=align)
    s_small = T.Sequencer(clips, mode=mode, align=align)
    for s in (s_long, s_small):
        s.queue(1)
    s_long.step(40.0)
    for _ in range(160):
        s_small.step(0.25)
    assert s_long.time == s_small.time == 40.0
    assert s_long.state == s_small.state and s_long.current_index == s_small.current_index
    assert s_long.weight == pytest.approx(s_small.weight, abs=1e-9)
    p_long, p_small = s_long.posture().joint_positions(), s_small.posture().joint_positions()
    assert np.abs(p_long - p_small).max() < 1e-6 * max(np.abs(p_small).max(), 1.0)
    assert np.abs(p_small[:, [0, 2]]).max() > 10 * walk.skeleton.height()  # it did walk on

    s = T.Sequencer(clips, mode=mode, align=align)
    t0 = time.perf_counter()
    p = s.step(1e6)
    p2 = s.step(1 / 30)
    assert time.perf_counter() - t0 < 1.0
    assert np.isfinite(p.joint_positions()).all() and np.isfinite(p2.joint_positions()).all()
    assert s.time == pytest.approx(1e6 + 1 / 30)
    with pytest.raises(MotionError, match="MAX_STEP"):
        s.step(2 * T.Sequencer.MAX_STEP)
    with pytest.raises(MotionError, match="dt"):
        s.step(float("inf"))


def _rotvec_offsets(m, ref, k0):
    """(F, J, 3) rotation vectors of m's rotations times ref's inverse from frame k0 (scipy)."""
    ra = Rotation.from_quat(_xyzw(m.rotations[k0:]).reshape(-1, 4))
    rb = Rotation.from_quat(_xyzw(ref.rotations[k0:]).reshape(-1, 4))
    return (ra * rb.inv()).as_rotvec().reshape(len(m) - k0, -1, 3)


def _settle_oracle(x0, v0, hl, frac=0.01):
    """Dense grid + brentq: R = max over joints of the peak |x_j(t)|, then the last time
    any joint's |x_j(t)| crosses frac * R."""
    y = 2 * math.log(2) / hl
    bb = v0 + y * x0

    def g(j, t):
        return np.linalg.norm(x0[j] + bb[j] * t) * math.exp(-y * t)

    t = np.linspace(0.0, 40 * hl, 40001)
    gg = np.linalg.norm(x0[None] + bb[None] * t[:, None, None], axis=-1) * np.exp(-y * t)[:, None]
    r = gg.max()
    last = 0.0
    for j in range(len(x0)):
        above = np.nonzero(gg[:, j] > frac * r)[0]
        if above.size:
            k = above[-1]
            root = brentq(lambda s, j=j: g(j, s) - frac * r, t[k], t[k + 1], xtol=1e-14)
            last = max(last, root)
    return last, r


def test_spring_settle_time_per_joint_bandai(shared_data):
    """The settle time covers every joint's offset, start velocity included (the old time
    left LowerLeg_L, which overshoots from 0.5 to 2.07 deg, at 8% of its start)."""
    loc = shared_data / BANDAI
    a = load_motion(loc / "dataset-1_walk_active_002.bvh")
    b = load_motion(loc / "dataset-2_walk-turn-left_normal_001.bvh")
    hl, ft = 0.1, a.frame_time
    m = T.inertialize(a, b, halflife=hl)
    k0 = len(a) - 1
    off = _rotvec_offsets(m, T.connect(a, b), k0)  # the offset added to the aligned b
    y = 2 * math.log(2) / hl
    x0 = off[0]
    v0 = (off[1] * math.exp(y * ft) - x0) / ft - y * x0  # from x(t) e^{yt} = x0 + (v0 + y x0) t
    tt = np.arange(40)[:, None, None] * ft
    model = (x0 + (v0 + y * x0) * tt) * np.exp(-y * tt)
    assert np.abs(model - off[:40]).max() < 1e-6  # the offsets are that spring
    got = T.spring_settle_time(hl, x0=x0, v0=v0)
    ref, peak = _settle_oracle(x0, v0, hl)
    assert got == pytest.approx(ref, rel=1e-6)
    ang = np.linalg.norm(off, axis=-1)  # (F, J) measured on the motion
    after = np.arange(len(ang)) * ft >= got
    assert ang[after].max() <= 0.01 * peak * (1 + 1e-6)
    assert ang[(np.arange(len(ang)) * ft < got)].max(axis=1)[-1] > 0.009 * peak  # tight
    # a single joint starting at 0 with a rate: its own peak is the reference
    v = np.array([[0.0, 2.0, 0.0]])
    t1, _ = _settle_oracle(np.zeros((1, 3)), v, hl)
    assert T.spring_settle_time(hl, x0=np.zeros((1, 3)), v0=v) == pytest.approx(t1, rel=1e-6)
    assert T.spring_settle_time(hl, x0=np.zeros((2, 3)), v0=np.zeros((2, 3))) == 0.0
    with pytest.raises(MotionError, match="x0"):
        T.spring_settle_time(hl, x0=np.zeros((2, 3)), v0=np.zeros((3, 3)))


def test_sequencer_inertialization_state_and_weight_per_joint(shared_data):
    """The stream leaves "transition" once every joint's offset stays below 1% of the
    largest peak (rotations and positions each against their own), and ``weight`` is 0.99
    there (measured against the same stream with the offset gone at once: halflife 1e-9)."""
    loc = shared_data / BANDAI
    clips = [
        load_motion(loc / "dataset-1_walk_active_002.bvh"),
        load_motion(loc / "dataset-2_walk-turn-left_normal_001.bvh"),
    ]
    s = T.Sequencer(clips, mode="inertialization", halflife=0.1)
    s0 = T.Sequencer(clips, mode="inertialization", halflife=1e-9)
    s.queue(1)
    s0.queue(1)
    dt = 1 / 120
    rows = []
    while s.current_index == 0 or s.clip_time < 1.0:
        p, p0 = s.step(dt), s0.step(dt)
        if s.current_index == 1:
            r = (
                Rotation.from_quat(_xyzw(p.rotations))
                * Rotation.from_quat(_xyzw(p0.rotations)).inv()
            )
            dp = np.concatenate(
                [[p.root_position - p0.root_position], p.translations - p0.translations]
            )
            rows.append((s.clip_time, s.state, s.weight, r.magnitude(), np.linalg.norm(dp, axis=1)))
    t = np.array([r[0] for r in rows])
    w = np.array([r[2] for r in rows])
    ang = np.array([r[3] for r in rows])  # (steps, J) radians
    pos = np.array([r[4] for r in rows])  # (steps, 1 + J) units
    frac = np.maximum(ang.max(axis=1) / ang.max(), pos.max(axis=1) / pos.max())
    inside = np.array([r[1] == "transition" for r in rows])
    assert inside[0] and not inside[-1] and np.all(np.diff(inside.astype(int)) <= 0)
    assert frac[~inside].max() <= 0.0102  # per joint, against the largest peak
    assert frac[inside][-1] > 0.008  # it does not wait much longer
    wt = w[inside]
    assert np.all(np.diff(wt) >= -1e-12) and 0 <= wt[0] < 0.2 and wt[-1] < 0.99
    assert wt[-1] > 0.985 and np.all(w[~inside] == 1.0)
    assert np.all(1 - wt >= frac[inside] * 0.98)  # what is left to come
    assert t[inside][-1] > T.spring_settle_time(0.1)  # the offsets' rates count: later


def test_bad_input_named_review(walk, run):
    """Review findings: each a MotionError naming the argument (no OverflowError, no
    300-digit frame count, no "Clip: motion ..." for a or b)."""
    one = walk[:1]
    for f, name in ((T.connect, "connect"), (T.crossfade, "crossfade"), (T.inertialize, "inert")):
        with pytest.raises(MotionError, match=rf"{name}\w*: a must have at least two frames"):
            f(one, run)
        with pytest.raises(MotionError, match=rf"{name}\w*: b must have at least two frames"):
            f(walk, one)
    with pytest.raises(MotionError, match=r"Sequencer clips\[1\] must have at least two"):
        T.Sequencer([walk, one])
    with pytest.raises(MotionError, match=r"inertialize: duration .* longer than b"):
        T.inertialize(walk, run, method="polynomial", duration=1e300)
    with pytest.raises(MotionError, match=r"inertialize: duration .* longer than b"):
        T.inertialize(walk, run, method="dead_blending", duration=run.duration + 1.0)
    with pytest.raises(MotionError, match=r"window of 1e\+300 s") as exc:
        T.find_transition(walk, run, window=1e300)
    assert len(str(exc.value)) < 200
    with pytest.raises(MotionError, match="key_times must be 1-D"):
        T.Clip(walk, key_times=[[0.1, 0.2], [0.3, 0.4]])
    # the quintic itself with a huge duration: finite, x0 + v0 t to first order (its Taylor
    # series at t = 0: x0, v0, a0 / 2 t^2 with a0 -> 0 as T -> inf)
    t = np.array([0.0, 0.5, 1.0])
    x = T.polynomial_decay(0.7, -1.3, t, 1e300)
    np.testing.assert_allclose(x, 0.7 - 1.3 * t, rtol=1e-12)


def test_from_gait_on_the_built_in_data_gives_clear_errors():
    # regression (fresh-clone trial): a KeyframeMotion raised a bare TypeError from deep inside,
    # and a motion without foot contacts told the user to pass key_times= / align=, which
    # from_gait does not take
    from animkit import data

    walk = data.load_default().motions["walk"]
    with pytest.raises(MotionError, match=r"to_motion\(fps\)"):
        T.Clip.from_gait(walk)
    still = data.builtin_motion("idle")
    with pytest.raises(MotionError, match=r"Clip\(motion, begin="):
        T.Clip.from_gait(still)
    w = walk.to_motion(30)
    c = T.Clip.from_gait(T.connect(w, w))  # what the error for two cycles advises works
    assert c.begin < c.blend_in < c.blend_out < c.end


def test_connect_foot_aligns_on_the_planted_foot(bandai):
    # the course's "aligned on the planted foot", picked per junction: the foot lowest over
    # a's last and b's first frame (found here from FK heights in the test)
    c = _walk_clip(bandai[0])
    seg = c.segment()
    sk = seg.skeleton
    p = seg.joint_positions()
    h = {n: p[-1, sk.index(n), 1] + p[0, sk.index(n), 1] for n in ("Foot_L", "Foot_R")}
    want = min(h, key=h.get)
    m = T.connect(c, c, align="foot")
    ref = T.connect(c, c, align=f"segment:{want}")
    np.testing.assert_array_equal(m.joint_positions(), ref.joint_positions())
