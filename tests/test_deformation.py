"""Motion warping, time warping and foot-skate cleanup (animkit.deformation), and the built-in
punch they are demonstrated on."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from animkit.data import MOTION_NAMES, builtin_motion, load_default

# ------------------------------------------------------------------ the built-in punch

#: sha256 (first 16 hex digits) of the other built-in motions sampled at 30 fps, rotations and
#: root positions rounded to 1e-10, computed on main before the punch was added: adding it
#: must leave them bit-identical.
_MOTION_HASHES = {
    "walk": "d7bd40b8df0d0cf3",
    "run": "909d51cf83e6d241",
    "idle": "9b7366b335f2c739",
    "wave": "6c1d551ec2f5e91c",
    "jump": "40ee3af8138bbe68",
}


def _digest(m) -> str:
    data = (np.round(m.rotations, 10) + 0.0).tobytes()
    data += (np.round(m.root_positions, 10) + 0.0).tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(_MOTION_HASHES))
def test_other_builtin_motions_unchanged(name):
    assert _digest(builtin_motion(name, 30)) == _MOTION_HASHES[name]


def test_punch_is_registered():
    assert "punch" in MOTION_NAMES
    km = load_default().motions["punch"]
    assert km.name == "punch"
    assert km.duration == pytest.approx(1.5)
    m = builtin_motion("punch", 30)
    assert m.num_frames == 46


def test_punch_fist_forward_at_0_80():
    m = builtin_motion("punch", 100)
    sk = m.skeleton
    jp = m.joint_positions()
    hand = jp[:, sk.index("right_hand")]
    chest = jp[:, sk.index("chest")]
    reach = hand[:, 2] - chest[:, 2]  # forward is +Z
    assert m.times[np.argmax(hand[:, 2])] == pytest.approx(0.80, abs=0.015)
    # a real strike: the fist travels forward by more than 30 cm, ends about shoulder high
    assert hand[:, 2].max() - hand[0, 2] > 0.3
    shoulder = jp[80, sk.index("right_upper_arm")]
    assert abs(hand[80, 1] - shoulder[1]) < 0.12
    assert reach[80] > 0.45
    # the arm is nearly straight at the key (elbow angle from FK positions)
    el = jp[80, sk.index("right_forearm")]
    a, b = shoulder - el, hand[80] - el
    cos = a @ b / np.linalg.norm(a) / np.linalg.norm(b)
    assert np.degrees(np.arccos(cos)) > 165
    # starts and ends in the same guard; feet stay down and planted
    assert np.allclose(m.rotations[0], m.rotations[-1], atol=1e-12)
    for foot in ("left_foot", "right_foot"):
        p = jp[:, sk.index(foot)]
        assert np.ptp(p[:, 0]) < 0.03 and np.ptp(p[:, 2]) < 0.03
    assert jp[..., 1].min() > -0.01
    # the left hand guards the face throughout
    lh = jp[:, sk.index("left_hand")]
    assert lh[:, 1].min() > 1.2 and lh[:, 2].min() > 0.2


# ------------------------------------------------------------------ motion warping

from scipy.spatial.transform import Rotation, Slerp  # noqa: E402

import animkit  # noqa: E402
from animkit.deformation import time_warp, warp, warp_ik, warp_weights  # noqa: E402
from animkit.errors import MotionError  # noqa: E402
from animkit.motion import Posture  # noqa: E402


def _sci(q):
    """animkit (w, x, y, z) -> scipy Rotation."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return Rotation.from_quat(q[:, [1, 2, 3, 0]])


def _brute_weight(t, k, bi, bo):
    """The documented weight, one time at a time."""
    if t < k - bi or t > k + bo:
        return 0.0
    if t == k:
        return 1.0
    s = (t - (k - bi)) / bi if t < k else ((k + bo) - t) / bo
    return 3 * s**2 - 2 * s**3


def _random_posture(sk, rng, scale=0.6):
    rv = rng.normal(size=(len(sk), 3)) * scale
    return Posture(sk, Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]], rng.normal(size=3))


@pytest.fixture(scope="module")
def punch():
    return builtin_motion("punch", 30)


def test_warp_weights_match_brute_force_and_are_c1():
    t = np.linspace(-0.5, 2.5, 3001)
    w = warp_weights(t, 0.8, 0.7, 0.5)
    assert np.allclose(w, [_brute_weight(x, 0.8, 0.7, 0.5) for x in t], atol=1e-15)
    dw = np.diff(w) / np.diff(t)
    # C1: the slope changes by at most 6 / blend^2 * dt = 0.024 between neighbouring samples
    # (a kink, e.g. a linear ramp, would jump by its whole slope 1 / 0.5 = 2)
    assert np.abs(np.diff(dw)).max() < 0.1
    assert w.max() == 1.0 and w[t < 0.1].max() == 0.0 and w[t > 1.3].max() == 0.0


def test_warp_matches_scipy_slerp_of_offsets(punch):
    rng = np.random.default_rng(3)
    sk = punch.skeleton
    key_t, bi, bo = 0.8, 0.7, 0.5  # 0.8 s is frame 24
    dest = _random_posture(sk, rng)
    out = warp(punch, key_t, dest, blend_in=bi, blend_out=bo)
    src = punch.rotations[24]
    for f in range(punch.num_frames):
        t = f / 30
        w = _brute_weight(t, key_t, bi, bo)
        if w == 0.0:
            assert np.array_equal(out.rotations[f], punch.rotations[f])
            assert np.array_equal(out.root_positions[f], punch.root_positions[f])
            continue
        r = _sci(punch.rotations[f])
        off = _sci(dest.rotations) * _sci(src).inv()
        # shortest arc of the offset, as the course's slerp on quaternions
        target = off * r
        expect = [Slerp([0, 1], Rotation.concatenate([r[j], target[j]]))(w) for j in range(len(sk))]
        got = _sci(out.rotations[f])
        for j in range(len(sk)):
            ang = (got[j] * expect[j].inv()).magnitude()
            assert ang < 1e-9, (f, j, ang)
        root = punch.root_positions[f] + w * (dest.root_position - punch.root_positions[24])
        assert np.allclose(out.root_positions[f], root, atol=1e-12)


def test_warp_equals_key_posture_at_key_frame(punch):
    rng = np.random.default_rng(5)
    dest = _random_posture(punch.skeleton, rng, 0.3)
    out = warp(punch, 0.8, dest, blend_in=0.7, blend_out=0.5)
    assert (_sci(out.rotations[24]) * _sci(dest.rotations).inv()).magnitude().max() < 1e-9
    assert np.allclose(out.root_positions[24], dest.root_position, atol=1e-12)
    assert np.allclose(out.joint_positions()[24], dest.joint_positions(), atol=1e-9)
    assert out.num_frames == punch.num_frames and out.frame_time == punch.frame_time


def test_warp_key_between_frames_uses_sampled_posture(punch):
    rng = np.random.default_rng(11)
    dest = _random_posture(punch.skeleton, rng, 0.3)
    k = 0.81  # between frames 24 (0.8) and 25 (0.8333)
    out = warp(punch, k, dest, blend_in=0.3, blend_out=0.3)
    a = (k - 24 / 30) * 30
    src = [Slerp([0, 1], _sci(punch.rotations[[24, 25], j]))(a) for j in range(len(punch.skeleton))]
    f = 27
    w = _brute_weight(f / 30, k, 0.3, 0.3)
    for j in range(len(punch.skeleton)):
        r = _sci(punch.rotations[f, j])
        target = _sci(dest.rotations[j]) * src[j].inv() * r
        expect = Slerp([0, 1], Rotation.concatenate([r, target]))(w)
        assert (_sci(out.rotations[f, j]) * expect.inv()).magnitude()[0] < 1e-9
    src_root = punch.root_positions[24] + a * (punch.root_positions[25] - punch.root_positions[24])
    assert np.allclose(
        out.root_positions[f], punch.root_positions[f] + w * (dest.root_position - src_root)
    )


def test_warp_several_keys_applied_in_order(punch):
    rng = np.random.default_rng(8)
    sk = punch.skeleton
    p1, p2 = _random_posture(sk, rng, 0.2), _random_posture(sk, rng, 0.2)
    both = warp(punch, [0.5, 0.9], [p1, p2], blend_in=[0.3, 0.2], blend_out=0.4)
    # brute force: one key after the other
    once = warp(punch, 0.5, p1, blend_in=0.3, blend_out=0.4)
    twice = warp(once, 0.9, p2, blend_in=0.2, blend_out=0.4)
    assert np.allclose(both.rotations, twice.rotations, atol=1e-12)
    assert np.allclose(both.root_positions, twice.root_positions, atol=1e-12)
    # the last key holds exactly; apart windows hold both
    assert np.allclose(both.joint_positions()[27], p2.joint_positions(), atol=1e-9)
    apart = warp(punch, [0.3, 1.2], [p1, p2], blend_in=0.2, blend_out=0.2)
    assert np.allclose(apart.joint_positions()[9], p1.joint_positions(), atol=1e-9)
    assert np.allclose(apart.joint_positions()[36], p2.joint_positions(), atol=1e-9)


def test_warp_ik_course_punch(punch):
    sk = punch.skeleton
    h = sk.index("right_hand")
    hand = punch.joint_positions()[24, h]
    out = warp_ik(punch, 0.8, {"right_hand": hand - [0.0, 0.2, 0.0]}, blend_in=0.7, blend_out=0.5)
    jp, j0 = out.joint_positions(), punch.joint_positions()
    assert np.allclose(jp[24, h], hand - [0, 0.2, 0], atol=1e-3)
    outside = (punch.times < 0.1 - 1e-9) | (punch.times > 1.3 + 1e-9)
    assert np.array_equal(out.rotations[outside], punch.rotations[outside])
    # the deformation grows towards the key and back: no pop
    dev = np.linalg.norm(jp[:, h] - j0[:, h], axis=-1)
    assert dev.argmax() == 24
    step = np.linalg.norm(np.diff(jp, axis=0), axis=-1).max()
    step0 = np.linalg.norm(np.diff(j0, axis=0), axis=-1).max()
    assert step < step0 + 0.02
    # the legs (outside the IK chain) are untouched
    for name in ("left_foot", "right_foot", "pelvis"):
        assert np.allclose(jp[:, sk.index(name)], j0[:, sk.index(name)], atol=1e-12)


def test_warp_motion_with_translations(shared_data):
    m = animkit.load(shared_data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh")
    assert m.translations is not None
    key = m.posture(20)  # warp frame 10 into the posture of frame 20
    t = 10 * m.frame_time
    out = warp(m, t, key, blend_in=0.2, blend_out=0.2)
    assert np.allclose(out.joint_positions()[10], key.joint_positions(), atol=1e-6)
    far = np.abs(m.times - t) > 0.2 + 1e-9
    assert np.array_equal(out.translations[far], m.translations[far])


def test_warp_saves_and_reloads_as_bvh(punch, tmp_path):
    hand = punch.joint_positions()[24, punch.skeleton.index("right_hand")]
    out = warp_ik(punch, 0.8, {"right_hand": hand - [0, 0.2, 0]}, blend_in=0.7, blend_out=0.5)
    path = tmp_path / "punch_warped.bvh"
    animkit.save(out, path)
    back = animkit.load(path)
    assert back.num_frames == out.num_frames
    assert back.frame_time == pytest.approx(out.frame_time, rel=1e-6)
    assert np.allclose(back.joint_positions(), out.joint_positions(), atol=1e-6)


def test_warp_bad_input(punch):
    key = punch.posture(24)
    kw = dict(blend_in=0.2, blend_out=0.2)
    with pytest.raises(MotionError, match="key_time"):
        warp(punch, float("nan"), key, **kw)
    with pytest.raises(MotionError, match="key_time"):
        warp(punch, 2.0, key, **kw)
    with pytest.raises(MotionError, match="blend_in"):
        warp(punch, 0.8, key, blend_in=-0.1, blend_out=0.2)
    with pytest.raises(MotionError, match="blend_out"):
        warp(punch, 0.8, key, blend_in=0.1, blend_out=float("inf"))
    with pytest.raises(MotionError, match="window"):
        warp(punch, 0.8, key, blend_in=0.9, blend_out=0.2)
    with pytest.raises(MotionError, match="window"):
        warp(punch, 0.8, key, blend_in=0.2, blend_out=1.0)
    rot = np.array(key.rotations)
    rot[3] = np.nan
    with pytest.raises(MotionError):
        warp(punch, 0.8, Posture(key.skeleton, rot, key.root_position), **kw)
    from animkit.data import humanoid_skeleton
    from animkit.skeleton import Skeleton

    sk = humanoid_skeleton()
    small = Skeleton(sk.names[:3], sk.parents[:3], sk.offsets[:3], name="small")
    with pytest.raises(MotionError, match="another skeleton"):
        warp(punch, 0.8, Posture.rest(small), **kw)
    with pytest.raises(MotionError, match="key_posture"):
        warp(punch, 0.8, "pose", **kw)
    with pytest.raises(MotionError, match="key times"):
        warp(punch, [0.5], [key, key], **kw)
    with pytest.raises(MotionError, match="blend_in"):
        warp(punch, [0.5, 0.9], [key, key], blend_in=[0.1, 0.1, 0.1], blend_out=0.1)
    with pytest.raises(MotionError, match="Motion"):
        warp(load_default().motions["punch"], 0.8, key, **kw)


# ------------------------------------------------------------------ time warping


def test_time_warp_source_times_match_scipy_slerp(punch):
    rng = np.random.default_rng(2)
    src = np.sort(rng.uniform(0, punch.duration, 40))
    out = time_warp(punch, src)
    assert out.num_frames == 40 and out.frame_time == punch.frame_time
    for j in (0, 5, 11, 17):
        expect = Slerp(punch.times, _sci(punch.rotations[:, j]))(src)
        assert (_sci(out.rotations[:, j]) * expect.inv()).magnitude().max() < 1e-9
    for c in range(3):
        assert np.allclose(
            out.root_positions[:, c], np.interp(src, punch.times, punch.root_positions[:, c])
        )


def test_time_warp_callable_and_knots(punch):
    slow = time_warp(punch, lambda t: t / 2, duration=2 * punch.duration)
    assert slow.num_frames == 2 * punch.num_frames - 1
    assert np.allclose(slow.rotations[::2], punch.rotations, atol=1e-12)
    scalar_only = time_warp(punch, lambda t: float(min(t, 1.0)), duration=1.2)
    assert np.allclose(scalar_only.rotations[:31], punch.rotations[:31], atol=1e-12)
    assert np.allclose(scalar_only.rotations[31:], punch.rotations[30], atol=1e-12)
    knots = [(0.0, 0.0), (1.0, 0.8), (1.5, 0.9), (2.5, 1.5)]
    out = time_warp(punch, knots)
    assert out.duration == pytest.approx(2.5)
    # passes through the knots (output time -> source frame)
    for to, ts in knots:
        f = round(to * 30)
        assert np.allclose(out.rotations[f], punch.posture_at(ts).rotations, atol=1e-9)
    # monotone: the fist's forward travel happens in the same order, never backwards in time
    hand = out.joint_positions()[:, punch.skeleton.index("right_hand"), 2]
    assert out.times[np.argmax(hand)] == pytest.approx(1.0, abs=0.05)


def test_time_warp_bad_input(punch):
    with pytest.raises(MotionError, match="decrease"):
        time_warp(punch, [0.0, 0.5, 0.4])
    with pytest.raises(MotionError, match="leave the motion"):
        time_warp(punch, [0.0, 0.5, 2.0])
    with pytest.raises(MotionError, match="finite"):
        time_warp(punch, [0.0, np.nan])
    with pytest.raises(MotionError, match="decrease"):
        time_warp(punch, lambda t: 1.0 - t, duration=1.0)
    with pytest.raises(MotionError, match="output times must increase"):
        time_warp(punch, [(0.0, 0.0), (1.0, 0.5), (0.5, 1.0)])
    with pytest.raises(MotionError, match="source times must not decrease"):
        time_warp(punch, [(0.0, 0.0), (1.0, 0.5), (2.0, 0.2)])
    with pytest.raises(MotionError, match="shape"):
        time_warp(punch, np.zeros((3, 3)))


# ------------------------------------------------------------------ foot-skate cleanup

import time  # noqa: E402

from animkit.contacts import find_feet, foot_contacts, foot_sliding  # noqa: E402
from animkit.deformation import cleanup_foot_skate, foot_skate_report  # noqa: E402

#: (file under shared/data or "builtin:walk", first frame measured: CMU's frame 0 is an
#: inserted T-pose)
_SKATE_CASES = [
    ("bvh/cmu_cgspeed_fairmotion/01_01.bvh", 1),
    ("bvh/bandai_namco/locomotion/dataset-1_walk_active_002.bvh", 0),
    ("bvh/bandai_namco/locomotion/dataset-2_walk-turn-left_normal_001.bvh", 0),
    ("bvh/bandai_namco/locomotion/dataset-1_walk_old_002.bvh", 0),
    ("bvh/cmu_cgspeed_delfem2/walk.bvh", 1),
    ("bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh", 0),
    ("builtin:walk", 0),
]


def _brute_sliding(m, c, feet):
    """Mean horizontal foot speed over consecutive frames both in contact, by loops."""
    p = m.joint_positions()
    total, n = 0.0, 0
    for k, j in enumerate(feet):
        for f in range(m.num_frames - 1):
            if c[f, k] and c[f + 1, k]:
                d = p[f + 1, j] - p[f, j]
                total += np.hypot(d[0], d[2]) / m.frame_time
                n += 1
    return total / n


def _leg_joints(sk, feet):
    """Joints below each hip (the hip is the ankle's grandparent), by walking up the tree."""
    hips = {int(sk.parents[sk.parents[j]]) for j in feet if sk.parents[sk.parents[j]] >= 0}
    out = set()
    for j in range(len(sk)):
        k = int(sk.parents[j])
        while k >= 0:
            if k in hips:
                out.add(j)
                break
            k = int(sk.parents[k])
    return out


@pytest.fixture(scope="module")
def skate_results(request):
    root = request.getfixturevalue("shared_data")
    out = {}
    for name, first in _SKATE_CASES:
        m = builtin_motion("walk", 30) if name.startswith("builtin:") else animkit.load(root / name)
        c = foot_contacts(m)
        out[name] = (m, c, cleanup_foot_skate(m, c), first)
    return out


@pytest.mark.parametrize("name", [n for n, _ in _SKATE_CASES])
def test_cleanup_removes_sliding_and_stays_close(skate_results, name):
    m, c, out, first = skate_results[name]
    sk = m.skeleton
    feet = find_feet(sk, m)
    h = animkit.contacts.body_height(m)
    before, after = _brute_sliding(m, c, feet), _brute_sliding(out, c, feet)
    assert before == pytest.approx(foot_sliding(m, c))  # the library's figure agrees
    assert after <= 0.3 * before, (before, after)  # at least 70% of the sliding removed
    p0, p1 = m.joint_positions()[first:], out.joint_positions()[first:]
    # close to the original: no joint moves more than 15% of the body height ...
    assert np.linalg.norm(p1 - p0, axis=-1).max() < 0.15 * h
    # ... and joints outside the legs move only with the body root (the pelvis adjustment)
    legs = _leg_joints(sk, feet)
    body = animkit.body.body_root(m)
    above = set()
    k = int(sk.parents[body])
    while k >= 0:
        above.add(k)
        k = int(sk.parents[k])
    shift = p1[:, body] - p0[:, body]
    assert np.linalg.norm(shift, axis=-1).max() < 0.07 * h
    for j in range(len(sk)):
        if j in legs or j in above:
            continue
        assert np.allclose(p1[:, j] - p0[:, j], shift, atol=1e-9 * h), sk.names[j]
    # no new pops: frame-to-frame moves and their changes stay within the original's
    step0 = np.linalg.norm(np.diff(p0, axis=0), axis=-1)
    step1 = np.linalg.norm(np.diff(p1, axis=0), axis=-1)
    assert step1.max() <= 1.05 * step0.max() + 0.01 * h
    acc0 = np.linalg.norm(np.diff(p0, 2, axis=0), axis=-1)
    acc1 = np.linalg.norm(np.diff(p1, 2, axis=0), axis=-1)
    assert acc1.max() <= acc0.max() + 0.025 * h


def test_cleanup_pins_one_position_per_contact(skate_results):
    m, c, out, _ = skate_results["bvh/bandai_namco/locomotion/dataset-1_walk_active_002.bvh"]
    sk = m.skeleton
    feet = find_feet(sk, m)
    p = out.joint_positions()
    h = animkit.contacts.body_height(m)
    for k, j in enumerate(feet):
        if sk.names[j].lower().startswith("toe"):
            continue
        f = 0
        while f < m.num_frames:  # each contact interval of the ankle, by a loop
            if not c[f, k]:
                f += 1
                continue
            g = f
            while g < m.num_frames and c[g, k]:
                g += 1
            seg = p[f:g, j]
            assert np.ptp(seg[:, 0]) < 1e-6 * h and np.ptp(seg[:, 2]) < 1e-6 * h
            assert np.ptp(seg[:, 1]) < 1e-6 * h  # one height too: the foot's ground height
            f = g


def test_cleanup_leaves_frames_far_from_contacts_untouched():
    m = builtin_motion("walk", 30)
    feet = find_feet(m.skeleton, m)
    c = np.zeros((m.num_frames, len(feet)), dtype=bool)
    c[30:40, 0] = True  # one left-ankle contact only
    out = cleanup_foot_skate(m, c, blend=0.1)
    # weight 0 (more than a blend time plus the pelvis smoothing's reach from the contact)
    far = np.r_[0:15, 55 : m.num_frames]
    assert np.array_equal(out.rotations[far], m.rotations[far])
    assert np.array_equal(out.root_positions[far], m.root_positions[far])
    # only the left leg's joints change anywhere
    changed = {
        m.skeleton.names[j]
        for j in np.nonzero(np.any(out.rotations != m.rotations, axis=(0, 2)))[0]
    }
    assert changed <= {"left_thigh", "left_shin", "left_foot"}
    p = out.joint_positions()[30:40, feet[0]]
    assert np.ptp(p[:, 0]) < 1e-9 and np.ptp(p[:, 2]) < 1e-9


def test_cleanup_blend_is_smooth_at_contact_edges():
    m = builtin_motion("walk", 60)
    feet = find_feet(m.skeleton, m)
    c = foot_contacts(m)
    out = cleanup_foot_skate(m, c, blend=0.15)
    ankle = out.joint_positions()[:, feet[0]]
    # the ankle's velocity has no jump where a contact starts or ends
    v = np.diff(ankle, axis=0) / m.frame_time
    v0 = np.diff(m.joint_positions()[:, feet[0]], axis=0) / m.frame_time
    assert (
        np.linalg.norm(np.diff(v, axis=0), axis=-1).max()
        <= 1.5 * np.linalg.norm(np.diff(v0, axis=0), axis=-1).max() + 0.2
    )


def test_cleanup_speed_cmu(shared_data):
    m = animkit.load(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    c = foot_contacts(m)
    cleanup_foot_skate(m[:50], c[:50])  # compile/warm the IK kernels
    t = time.perf_counter()
    cleanup_foot_skate(m, c)
    # the target is < 1 s (see benchmarks/bench_deformation.py); loose here for loaded machines
    assert time.perf_counter() - t < 3.0


def test_foot_skate_report_figures():
    m = builtin_motion("walk", 30)
    c = foot_contacts(m)
    out = cleanup_foot_skate(m, c)
    r = foot_skate_report(m, out, c)
    feet = find_feet(m.skeleton, m)
    assert r.sliding_before == pytest.approx(_brute_sliding(m, c, feet), rel=1e-12)
    assert r.sliding_after == pytest.approx(_brute_sliding(out, c, feet), rel=1e-12)
    assert 0.3 < r.sliding_before < 0.4  # the built-in walk's feet slide about 34 cm/s
    assert r.sliding_drop > 0.9
    p0, p1 = m.joint_positions(), out.joint_positions()
    assert r.max_deviation == pytest.approx(np.linalg.norm(p1 - p0, axis=-1).max())
    assert r.max_jump_after == pytest.approx(np.linalg.norm(np.diff(p1, axis=0), axis=-1).max())
    assert r.max_other_deviation < 1e-9
    text = str(r)
    assert "foot sliding" in text and "removed" in text


def test_cleanup_bad_input():
    m = builtin_motion("walk", 30)
    c = foot_contacts(m)
    with pytest.raises(MotionError, match="contacts must have shape"):
        cleanup_foot_skate(m, c[:, :2])
    with pytest.raises(MotionError, match="contacts must have shape"):
        cleanup_foot_skate(m, c[:-1])
    with pytest.raises(MotionError, match="booleans"):
        cleanup_foot_skate(m, c.astype(float) * 2)
    with pytest.raises(MotionError, match="blend"):
        cleanup_foot_skate(m, c, blend=-0.1)
    with pytest.raises(MotionError, match="blend"):
        cleanup_foot_skate(m, c, blend=float("nan"))
    with pytest.raises(MotionError, match="reach"):
        cleanup_foot_skate(m, c, reach=1.5)
    with pytest.raises(MotionError, match="feet"):
        cleanup_foot_skate(m, feet=["no_such_joint"])
    with pytest.raises(MotionError, match="Motion"):
        cleanup_foot_skate(load_default().motions["walk"])
    with pytest.raises(MotionError, match="same skeleton and length"):
        foot_skate_report(m, m[:10])


# ------------------------------------------------------------------ review fixes: Z-up, bounds

from animkit.editing import convert, transform, up_axis_matrix  # noqa: E402
from animkit.up_axis import detect_up  # noqa: E402


def _brute_sliding_up(m, c, feet, up):
    """As :func:`_brute_sliding` with the horizontal plane taken across axis ``up`` (0-2)."""
    p = m.joint_positions()
    hor = [a for a in range(3) if a != up]
    total, n = 0.0, 0
    for k, j in enumerate(feet):
        for f in range(m.num_frames - 1):
            if c[f, k] and c[f + 1, k]:
                d = p[f + 1, j] - p[f, j]
                total += np.hypot(d[hor[0]], d[hor[1]]) / m.frame_time
                n += 1
    return total / n if n else float("nan")


def test_cleanup_z_up_makehuman_zombie(shared_data):
    m = animkit.load(shared_data / "bvh/makehuman/zombieWalk1.bvh")
    assert detect_up(m) == "z"
    sk = m.skeleton
    feet = find_feet(sk, m)
    # the oracle's contacts: found on the file turned Y-up by the editing module
    c = foot_contacts(convert(m, up="z"))
    names = [sk.names[j] for j in feet]
    for side in ("_L", "_R"):  # both feet touch the ground in this walk
        assert any(c[:, k].sum() >= 3 for k, n in enumerate(names) if n.endswith(side))
    out = cleanup_foot_skate(m)
    # sliding across the file's ground plane (X, Y of the Z-up data), by loops
    before = _brute_sliding_up(m, c, feet, 2)
    after = _brute_sliding_up(out, c, feet, 2)
    assert after <= 0.3 * before, (before, after)
    # the result stays in the file's own axes: same skeleton, head above the hips along +Z
    assert np.array_equal(out.skeleton.offsets, sk.offsets)
    p = out.joint_positions()
    assert np.all(p[:, sk.index("Head"), 2] > p[:, sk.index("Root"), 2] + 0.3 * np.ptp(p[..., 2]))
    assert detect_up(out) == "z"
    # the report measures in Y-up too, with contacts on every foot column that has them
    r = foot_skate_report(m, out, c)
    assert r.sliding_before == pytest.approx(before, rel=1e-9)
    assert r.sliding_drop >= 0.7
    assert dict(zip(r.feet, r.contact_frames, strict=True)) == {
        n: int(c[:, k].sum()) for k, n in enumerate(names)
    }


def test_cleanup_z_up_equals_y_up_cleanup_turned():
    walk = builtin_motion("walk", 30)
    mat = up_axis_matrix("z").T  # Y-up -> Z-up
    zwalk = transform(walk, mat)
    assert detect_up(zwalk) == "z"
    c = foot_contacts(walk)
    ref = transform(cleanup_foot_skate(walk, c), mat)  # oracle: clean in Y-up, then turn
    out = cleanup_foot_skate(zwalk, c)
    assert np.allclose(out.joint_positions(), ref.joint_positions(), atol=1e-9)
    feet = find_feet(walk.skeleton, walk)
    c = np.zeros((walk.num_frames, len(feet)), dtype=bool)
    c[30:40, 0] = True
    out = cleanup_foot_skate(zwalk, c)
    # frames the cleanup does not touch come back bit for bit (an exact change of axes)
    far = np.r_[0:15, 55 : walk.num_frames]
    assert np.array_equal(out.rotations[far], zwalk.rotations[far])
    assert np.array_equal(out.root_positions[far], zwalk.root_positions[far])
    assert out.skeleton is zwalk.skeleton


def test_foot_skate_report_without_contacts():
    m = builtin_motion("walk", 30)
    c = np.zeros((m.num_frames, len(find_feet(m.skeleton, m))), dtype=bool)
    out = cleanup_foot_skate(m, c)
    r = foot_skate_report(m, out, c)
    assert np.isnan(r.sliding_before) and np.isnan(r.sliding_drop)
    assert r.contact_frames == (0, 0, 0, 0)
    text = str(r)
    assert "no foot contacts" in text and "100" not in text and "nan%" not in text


def test_cleanup_blend_and_time_warp_duration_bounds():
    m = builtin_motion("walk", 30)
    c = foot_contacts(m)
    for bad in (1e300, float("inf"), m.duration + 1.0):
        with pytest.raises(MotionError, match="blend"):
            cleanup_foot_skate(m, c, blend=bad)
    cleanup_foot_skate(m[:2], c[:2])  # the default blend is fine on a short motion
    punch = builtin_motion("punch", 30)
    t = time.perf_counter()
    with pytest.raises(MotionError, match=r"duration.*frames"):
        time_warp(punch, lambda s: np.minimum(s, 1.0), duration=1e9)
    with pytest.raises(MotionError, match=r"times \(knots\).*frames"):
        time_warp(punch, [(0.0, 0.0), (1e9, 1.0)])
    assert time.perf_counter() - t < 1.0


def test_cleanup_warns_when_the_up_axis_is_unclear():
    walk = builtin_motion("walk", 30)
    tilted = transform(walk, Rotation.from_euler("x", 45, degrees=True).as_matrix())
    assert detect_up(tilted) is None  # head and feet found, along no single axis
    c = foot_contacts(walk)
    with pytest.warns(animkit.errors.AnimkitWarning, match="up axis is unclear"):
        cleanup_foot_skate(tilted, c)
