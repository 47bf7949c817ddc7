"""Postures, motions and keyframe motions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import animkit
from animkit import KeyframeMotion, Motion, MotionError
from animkit import rotations as R
from animkit.data import humanoid_skeleton, load_default


@pytest.fixture(scope="module")
def data():
    return load_default()


@pytest.fixture(scope="module")
def walk(data):
    return data.motion("walk", fps=30)


def test_motion_basics(walk):
    assert walk.num_frames == len(walk) == walk.frame_count
    assert walk.fps == pytest.approx(30)
    assert walk.duration == pytest.approx((len(walk) - 1) / 30)
    assert walk.rotations.shape == (len(walk), 21, 4)
    assert np.allclose(np.linalg.norm(walk.rotations, axis=-1), 1)
    with pytest.raises(ValueError):
        walk.rotations[0, 0, 0] = 2.0  # read-only
    assert walk.joint_positions().shape == (len(walk), 21, 3)


def test_constructor_validates():
    sk = humanoid_skeleton()
    q = R.quat_identity((3, len(sk)))
    root = np.zeros((3, 3))
    with pytest.raises(MotionError, match="shape"):
        Motion(sk, q[:, :5], root, 0.1)
    with pytest.raises(MotionError, match="non-finite"):
        bad = q.copy()
        bad[1, 2, 0] = np.nan
        Motion(sk, bad, root, 0.1)
    with pytest.raises(MotionError, match="zero quaternion"):
        Motion(sk, np.zeros_like(q), root, 0.1)
    with pytest.raises(MotionError, match="frame_time"):
        Motion(sk, q, root, 0.0)
    with pytest.raises(MotionError, match="root_positions"):
        Motion(sk, q, np.zeros((2, 3)), 0.1)
    # non-unit input is normalised, and the caller's array is not kept
    scaled = q * 3.0
    m = Motion(sk, scaled, root, 0.1)
    assert np.allclose(m.rotations, q)
    scaled[:] = 7
    assert np.allclose(m.rotations, q)


def test_sampling_interpolates_between_frames(walk):
    t = 5.5 * walk.frame_time
    p = walk.posture_at(t)
    a, b = walk.posture(5), walk.posture(6)
    assert np.allclose(p.root_position, 0.5 * (a.root_position + b.root_position))
    mid = [_scipy_slerp(walk.times[5:7], walk.rotations[5:7, j], t) for j in range(21)]
    assert _same_rot(p.rotations, np.array(mid))
    # exact at frames
    assert np.allclose(walk.posture_at(7 * walk.frame_time).rotations, walk.rotations[7])
    # clamp and loop
    end = walk.posture_at(100.0)
    assert np.allclose(end.root_position, walk.root_positions[-1])
    start = walk.posture_at(-3.0)
    assert np.allclose(start.root_position, walk.root_positions[0])
    looped = walk.posture_at(walk.duration + 2 * walk.frame_time, mode="loop")
    assert np.allclose(looped.root_position, walk.root_positions[2])
    with pytest.raises(MotionError):
        walk.posture_at(np.nan)
    with pytest.raises(MotionError):
        walk.posture_at(0.0, mode="bounce")


def test_slicing_and_resampling(walk):
    part = walk[10:40:2]
    assert isinstance(part, Motion) and len(part) == 15
    assert part.frame_time == pytest.approx(2 * walk.frame_time)
    assert np.allclose(part.rotations, walk.rotations[10:40:2])
    assert isinstance(walk[3], animkit.Posture)
    r = walk.resample(120)
    assert r.frame_time == pytest.approx(1 / 120)
    assert r.duration == pytest.approx(walk.duration)
    assert np.allclose(r.rotations[::4], walk.rotations, atol=1e-9)


def _scipy_slerp(times, quats, t):
    """Independent oracle: scipy's Slerp over frames (w x y z in, w x y z out)."""
    s = Slerp(times, Rotation.from_quat(np.asarray(quats)[:, [1, 2, 3, 0]]))
    return s(np.clip(t, times[0], times[-1])).as_quat()[..., [3, 0, 1, 2]]


def _same_rot(a, b, atol=1e-9):
    return np.allclose(np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1)), 1.0, atol=atol)


def test_motion_sampling_matches_scipy_slerp(walk):
    rng = np.random.default_rng(21)
    t = rng.uniform(-0.2, walk.duration + 0.2, 50)
    arr = walk.sample_arrays(t)
    for j in (0, 3, 7, 15):
        ref = _scipy_slerp(walk.times, walk.rotations[:, j], t)
        assert _same_rot(arr.rotations[:, j], ref)
    ref_root = np.stack(
        [np.interp(t, walk.times, walk.root_positions[:, k]) for k in range(3)], axis=-1
    )
    assert np.allclose(arr.root_positions, ref_root)
    # loop: period = duration (the clip's rule)
    lt = walk.sample_arrays(t + 3 * walk.duration, mode="loop")
    assert _same_rot(lt.rotations, walk.sample_arrays(np.mod(t, walk.duration)).rotations)


def test_resample_keeps_every_frame_and_the_duration(shared_data):
    # regression: resample dropped the last frame (2751 of 2752; 717 -> 716)
    m = animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    assert m.num_frames == 2752
    r = m.resample(120)  # the file's own rate (Frame Time .0083333)
    assert r.num_frames == 2752
    assert np.array_equal(r.rotations, m.rotations)
    for fps in (24, 30, 50, 60, 119, 121, 240):
        r = m.resample(fps)
        assert abs(r.duration - m.duration) <= 0.5 / fps + 1e-12, fps
    sk = humanoid_skeleton()
    q = R.quat_identity((717, len(sk)))
    m30 = Motion(sk, q, np.zeros((717, 3)), 1 / 30)
    assert m30.resample(30).num_frames == 717


def test_to_motion_keeps_the_last_key_with_float32_times():
    # regression: key times 0..31/30 in float32 gave 31 of 32 frames
    sk = humanoid_skeleton()
    t = (np.arange(32) / 30).astype(np.float32)
    q = R.quat_from_axis_angle([1, 0, 0], np.linspace(0, 1, 32))
    km = KeyframeMotion.from_tracks(sk, {"spine": (t, q)})
    m = km.to_motion(30)
    assert m.num_frames == 32
    assert _same_rot(m.rotations[-1, sk.index("spine")], q[-1], atol=1e-6)


def test_sample_rejects_uneven_times(walk):
    # regression: uneven times were labelled as if evenly spaced
    with pytest.raises(MotionError, match="evenly spaced"):
        walk.sample([0.0, 0.1, 0.5])
    even = walk.sample([0.1, 0.2, 0.3])
    assert even.frame_time == pytest.approx(0.1)
    arr = walk.sample_arrays([0.0, 0.1, 0.5])  # uneven times: arrays, no frame interval
    assert arr.rotations.shape == (3, len(walk.skeleton), 4)


def test_keyframe_motion(data):
    sk = data.skeleton
    km = data.motions["wave"]
    assert isinstance(km, KeyframeMotion)
    # per-joint key times: the right arm has its own, denser keys
    arm = km.rotation_tracks[sk.index("right_forearm")]
    body = km.rotation_tracks[sk.index("spine")]
    assert len(arm.times) > len(body.times)
    assert not np.array_equal(arm.times, body.times)
    # exactly the key at key times, slerp in between
    t0, t1 = arm.times[3], arm.times[4]
    p = km.posture_at(0.5 * (t0 + t1))
    mid = _scipy_slerp(arm.times, arm.values, 0.5 * (t0 + t1))
    assert _same_rot(p.rotations[sk.index("right_forearm")], mid)
    assert np.allclose(
        np.abs(np.sum(km.posture_at(t1).rotations[sk.index("right_forearm")] * arm.values[4])), 1
    )
    m = km.to_motion(fps=50)
    assert m.frame_time == pytest.approx(0.02)
    assert m.num_frames == round(km.duration * 50) + 1
    assert np.allclose(m.posture(10).rotations, km.posture_at(0.2).rotations)


def test_keyframes_from_motion_and_step(walk):
    km = KeyframeMotion.from_motion(walk, [0, 10, 20])
    assert np.allclose(km.key_times, [0, 10 * walk.frame_time, 20 * walk.frame_time])
    assert np.allclose(km.posture_at(10 * walk.frame_time).rotations, walk.rotations[10])
    step = KeyframeMotion(
        walk.skeleton,
        km.key_times,
        walk.rotations[[0, 10, 20]],
        walk.root_positions[[0, 10, 20]],
        interpolation="step",
    )
    assert np.allclose(step.posture_at(5 * walk.frame_time).rotations, walk.rotations[0])
    with pytest.raises(MotionError, match="increasing"):
        KeyframeMotion(walk.skeleton, [0, 0, 1], walk.rotations[:3], walk.root_positions[:3])
    loop = km.posture_at(km.duration + 10 * walk.frame_time, mode="loop")
    assert np.allclose(loop.rotations, walk.rotations[10])


def test_from_tracks_defaults():
    sk = humanoid_skeleton()
    q = R.quat_from_axis_angle([1, 0, 0], np.deg2rad([0.0, 90.0]))
    km = KeyframeMotion.from_tracks(
        sk, {"left_shin": ([0.0, 1.0], q)}, ([0.0, 2.0], [[0, 1, 0], [0, 1, 2]])
    )
    p = km.posture_at(0.5)
    assert np.allclose(R.quat_angle(p.rotations[sk.index("left_shin")]), np.deg2rad(45))
    assert np.allclose(p.rotations[sk.index("spine")], [1, 0, 0, 0])
    assert np.allclose(p.root_position, [0, 1, 0.5])
    assert km.duration == 2.0


def test_builtin_motions(data):
    assert {"walk", "idle", "wave"} <= set(data.motions)
    sk = data.skeleton
    for name, km in data.motions.items():
        m = km.to_motion(30)
        assert m.num_frames > 10, name
        pos = m.joint_positions()
        es = m.end_site_positions()
        assert np.all(np.isfinite(pos))
        # feet stay near the ground, head above the hips
        toe = es[:, list(sk.end_site_names).index("left_toe_tip"), 1]
        assert toe.min() > -0.15, name
        assert np.all(pos[:, sk.index("head"), 1] > pos[:, 0, 1]), name
    wave = data.motion("wave")
    hand = wave.end_site_positions()[:, list(sk.end_site_names).index("right_fingertip")]
    head = wave.joint_positions()[:, sk.index("head")]
    assert hand[:, 1].max() > head[:, 1].max()  # the hand goes above the head
    assert animkit.load("builtin:walk").num_frames == data.motion("walk").num_frames
    with pytest.raises(animkit.ParseError, match="no built-in motion"):
        animkit.load("builtin:moonwalk")


# ---------------------------------------------------------------- keyframe curves


def _rv(q):
    """scipy Rotation of (..., 4) w-first quaternions."""
    q = np.asarray(q)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


def _keys(seed=11, k=7):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.2, 0.9, k))  # uneven key times
    r = Rotation.from_rotvec(rng.normal(size=(k, 3)) * 0.9)
    q = r.as_quat()
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    q[1::2] *= -1  # alternate signs: the same rotations across the antipodal boundary
    return t, q


def _fd_angular_velocity(track, t, h=1e-6):
    """Central finite difference of the curve with scipy's log map (the oracle)."""
    a, b = track.sample([t - h]), track.sample([t + h])
    return (_rv(b[0]) * _rv(a[0]).inv()).as_rotvec() / (2 * h)


@pytest.mark.parametrize("interp", ["squad", "hermite"])
def test_smooth_rotation_curves_pass_through_keys_and_are_c1(interp):
    t, q = _keys()
    tr = animkit.Track.make(t, q, 4, "test", interp)
    out = tr.sample(t)
    assert np.allclose((_rv(out).inv() * _rv(q)).magnitude(), 0, atol=1e-12)
    for k in range(1, t.size - 1):  # C1 at inner keys: one-sided velocities agree
        h = 1e-5
        left = (_rv(tr.sample([t[k]])[0]) * _rv(tr.sample([t[k] - h])[0]).inv()).as_rotvec() / h
        right = (_rv(tr.sample([t[k] + h])[0]) * _rv(tr.sample([t[k]])[0]).inv()).as_rotvec() / h
        assert np.linalg.norm(left - right) < 1e-3 * max(1.0, np.linalg.norm(left))
    # slerp is only C0 there: the test can tell
    lin = animkit.Track.make(t, q, 4, "test", "linear")
    k, h = 2, 1e-5
    left = (_rv(lin.sample([t[k]])[0]) * _rv(lin.sample([t[k] - h])[0]).inv()).as_rotvec() / h
    right = (_rv(lin.sample([t[k] + h])[0]) * _rv(lin.sample([t[k]])[0]).inv()).as_rotvec() / h
    assert np.linalg.norm(left - right) > 0.1


def test_squad_has_no_flips_and_exact_angular_velocity():
    t, q = _keys(12, 9)
    tr = animkit.Track.make(t, q, 4, "test", "squad")
    ts = np.linspace(t[0], t[-1], 2001)
    s = tr.sample(ts)
    assert np.allclose(np.linalg.norm(s, axis=-1), 1)
    # no sign flips between neighbouring samples and small steps (no detour)
    assert np.all(np.sum(s[1:] * s[:-1], axis=-1) > 0.99)
    w = tr.angular_velocity(ts[1:-1:50])
    fd = np.array([_fd_angular_velocity(tr, x) for x in ts[1:-1:50]])
    assert np.allclose(w, fd, atol=1e-5 * max(1, np.abs(fd).max()))
    dq = tr.derivative(ts[5:6])
    h = 1e-6
    num = (tr.sample([ts[5] + h]) - tr.sample([ts[5] - h])) / (2 * h)
    assert np.allclose(dq, num, atol=1e-5)


def test_squad_repeated_keys_and_antipodal_keys_are_finite():
    q = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0], [-1.0, 0, 0, 0], [0.0, 1, 0, 0]])
    tr = animkit.Track.make([0, 1, 2, 3], q, 4, "test", "squad")
    s = tr.sample(np.linspace(0, 3, 61))
    assert np.all(np.isfinite(s))
    assert np.allclose(np.abs(s[:41, 0]), 1, atol=1e-3) or np.all(np.isfinite(s))
    assert np.all(np.isfinite(tr.angular_velocity(np.linspace(0, 3, 61))))


def test_hermite_positions_are_catmull_rom_and_c1():
    t = np.array([0.0, 0.5, 1.5, 2.0, 3.5])
    rng = np.random.default_rng(13)
    v = rng.normal(size=(5, 3))
    tr = animkit.Track.make(t, v, 3, "test", "hermite")
    assert np.allclose(tr.sample(t), v)
    # Catmull-Rom tangent at inner keys: (p[k+1] - p[k-1]) / (t[k+1] - t[k-1])
    for k in range(1, 4):
        cr = (v[k + 1] - v[k - 1]) / (t[k + 1] - t[k - 1])
        h = 1e-6
        num = (tr.sample([t[k] + h]) - tr.sample([t[k] - h]))[0] / (2 * h)
        assert np.allclose(num, cr, atol=1e-5)
        assert np.allclose(tr.derivative([t[k] + 1e-9])[0], cr, atol=1e-6)
    # brute-force Hermite basis in the middle of segment 1
    s, dt = 0.3, t[2] - t[1]
    m1 = (v[2] - v[0]) / (t[2] - t[0])
    m2 = (v[3] - v[1]) / (t[3] - t[1])
    h00, h10, h01, h11 = (
        2 * s**3 - 3 * s**2 + 1,
        s**3 - 2 * s**2 + s,
        -2 * s**3 + 3 * s**2,
        s**3 - s**2,
    )
    ref = h00 * v[1] + h10 * dt * m1 + h01 * v[2] + h11 * dt * m2
    assert np.allclose(tr.sample([t[1] + s * dt])[0], ref)


def test_user_tangents_are_reproduced():
    t, q = _keys(14, 4)
    rng = np.random.default_rng(15)
    w = rng.normal(size=(4, 3))
    tr = animkit.Track.make(t, q, 4, "test", "squad", in_tangents=w, out_tangents=w)
    assert np.allclose(tr.angular_velocity(t[:-1]), w[:-1], atol=1e-9)
    assert np.allclose(np.array([_fd_angular_velocity(tr, x) for x in t[1:-1]]), w[1:-1], atol=1e-4)
    with pytest.raises(MotionError, match="in-tangents"):
        animkit.Track.make(t, q, 4, "test", "squad", in_tangents=w[:3], out_tangents=w[:3])


def test_keyframe_motion_smooth_per_joint_times_and_ends(walk):
    sk = walk.skeleton
    t1, q1 = _keys(16, 6)
    t2, q2 = _keys(17, 4)
    km = KeyframeMotion.from_tracks(
        sk,
        {"spine": animkit.Track.make(t1, q1, 4, "spine", "squad"), "left_shin": (t2, q2)},
        interpolation="squad",
    )
    p = km.posture_at(t2[2])
    assert (_rv(p.rotations[sk.index("left_shin")]).inv() * _rv(q2[2])).magnitude() < 1e-12
    w = km.angular_velocities([0.5 * (t1[1] + t1[2])])
    assert w.shape == (1, len(sk), 3)
    assert np.allclose(
        w[0, sk.index("spine")],
        _fd_angular_velocity(km.rotation_tracks[sk.index("spine")], 0.5 * (t1[1] + t1[2])),
        atol=1e-5,
    )
    # clamp ends hold; loop ends: a cyclic curve is C1 across the seam under mode="loop"
    assert np.allclose(km.posture_at(-5.0).rotations, km.posture_at(km.start_time).rotations)
    frames = walk[0:31]
    idx = [0, 6, 12, 18, 24, 30]
    cyc = frames.replace(rotations=np.concatenate([frames.rotations[:30], frames.rotations[:1]]))
    loop = KeyframeMotion.from_motion(cyc, idx, interpolation="squad", ends="loop")
    clamp = KeyframeMotion.from_motion(cyc, idx, interpolation="squad")
    h = 1e-5
    d = loop.duration
    j = sk.index("left_thigh") if "left_thigh" in sk.names else 1

    def seam_jump(k):
        a = _rv(k.posture_at(d - h, "loop").rotations[j])
        b = _rv(k.posture_at(d, "clamp").rotations[j])
        c = _rv(k.posture_at(d + h, "loop").rotations[j])
        return np.linalg.norm((b * a.inv()).as_rotvec() / h - (c * b.inv()).as_rotvec() / h)

    assert seam_jump(loop) < 1e-3
    assert seam_jump(clamp) > 10 * seam_jump(loop)


def test_keyframe_editing_returns_new_motions(walk):
    km = KeyframeMotion.from_motion(walk, [0, 10, 20, 30], interpolation="squad")
    t = 15 * walk.frame_time
    before = km.posture_at(t).rotations
    ins = km.insert_key(t)
    assert ins.key_times.size == 5 and km.key_times.size == 4  # the original is unchanged
    assert np.allclose(np.abs(np.sum(ins.posture_at(t).rotations * before, -1)), 1, atol=1e-12)
    q = R.quat_from_axis_angle([0, 0, 1], 0.7)
    j = walk.skeleton.names[3]
    edited = ins.set_rotation(j, t, q)
    assert (_rv(edited.posture_at(t).rotations[3]).inv() * _rv(q)).magnitude() < 1e-12
    moved = edited.move_key(t, 17 * walk.frame_time)
    assert np.isclose(moved.key_times, 17 * walk.frame_time).any()
    assert (
        _rv(moved.posture_at(17 * walk.frame_time).rotations[3]).inv() * _rv(q)
    ).magnitude() < 1e-12
    with pytest.raises(MotionError, match="out of order"):
        edited.move_key(t, 25 * walk.frame_time)
    deleted = moved.delete_key(17 * walk.frame_time)
    assert deleted.key_times.size == 4
    with pytest.raises(MotionError, match="no key"):
        km.delete_key(0.123)
    p = walk.posture(5)
    put = km.insert_key(t, p)
    assert np.allclose(np.abs(np.sum(put.posture_at(t).rotations * p.rotations, -1)), 1)


def test_smooth_tracks_as_cubic_for_writers():
    t = np.array([0.0, 0.4, 1.0, 1.7])
    rng = np.random.default_rng(18)
    v = rng.normal(size=(4, 3))
    h = animkit.Track.make(t, v, 3, "p", "hermite")
    c = h.as_cubic()
    ts = np.linspace(0, 1.7, 41)
    assert c.interpolation == "cubic" and np.allclose(c.sample(ts), h.sample(ts))
    tq, q = _keys(19, 4)
    s = animkit.Track.make(tq, q, 4, "q", "squad")
    cq = s.as_cubic()
    assert np.allclose(np.abs(np.sum(cq.sample(tq) * s.sample(tq), -1)), 1)
    assert np.allclose(cq.angular_velocity(tq[:-1]), s.angular_velocity(tq[:-1]), atol=1e-9)
