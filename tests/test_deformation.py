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
