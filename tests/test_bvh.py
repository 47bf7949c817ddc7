"""BVH reading and writing: real files against independent tools, round trips, dialect quirks."""

from __future__ import annotations

import csv
import json
import os
import warnings

import numpy as np
import pytest

import animkit
from animkit import AnimkitWarning, ParseError
from animkit.io import bvh as bvhio
from conftest import BVH_FILES, stem

# ----------------------------------------------------------------------------- references


@pytest.mark.parametrize("rel", BVH_FILES, ids=stem)
def test_world_positions_match_blender(shared_data, rel):
    motion = animkit.load(shared_data / rel)
    ref = json.loads(
        (shared_data / "reference/bvh_world_positions_blender" / f"{stem(rel)}.json").read_text()
    )
    names = list(motion.skeleton.names)
    idx = [names.index(n) for n in ref["joints"]]
    # Blender holds the last pose after the end (1-frame files are referenced at frames 0, 1)
    frames = np.minimum(ref["frames"], motion.num_frames - 1)
    ours = motion.joint_positions()[frames][:, idx]
    theirs = np.asarray(ref["positions"])
    height = motion_height(motion)
    assert ours.shape == theirs.shape
    assert np.abs(ours - theirs).max() <= 1e-4 * height


def motion_height(motion):
    from animkit.info import estimate_body_size

    return estimate_body_size(motion).height


BVHTOOLBOX = [
    "test_freebvh",
    "test_mocapbank",
    "walk",
    "AV_8Walk_Meredith_HVHA_Rep1",
    "Geno_stance",
    "sinusoidal",
]


def _read_pos_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = [h.strip() for h in rows[0]]
    data = np.array([[float(x) for x in r] for r in rows[1:] if r])
    return header, data


def _compare_bvhtoolbox(motion, header, data):
    sk = motion.skeleton
    pos = motion.joint_positions()
    es = motion.end_site_positions()
    cols = {}
    for j, n in enumerate(sk.names):
        cols[n] = pos[:, j]
    for e, p in enumerate(sk.end_site_parents):
        cols[f"{sk.names[p]}_End"] = es[:, e]
    assert data.shape[0] == motion.num_frames
    assert np.allclose(data[:, 0], motion.times, atol=1e-5)
    names = [h[:-2] for h in header[1::3]]
    assert set(names) == set(cols)  # every joint and end site is there
    ours = np.stack([cols[n] for n in names], axis=1)
    theirs = data[:, 1:].reshape(data.shape[0], -1, 3)
    return np.abs(ours - theirs).max()


@pytest.mark.parametrize("name", BVHTOOLBOX)
def test_world_positions_match_bvhtoolbox(shared_data, name):
    rel = next(r for r in BVH_FILES if stem(r) == name)
    motion = animkit.load(shared_data / rel)
    header, data = _read_pos_csv(
        shared_data / "reference/bvh_world_positions_bvhtoolbox" / f"{name}_pos.csv"
    )
    assert _compare_bvhtoolbox(motion, header, data) <= 1e-4 * motion_height(motion)


def test_walk01_matches_bvhtoolbox_repo(shared_data):
    motion = animkit.load(shared_data / "bvh/bvh-toolbox/walk01.bvh")
    ref = shared_data / "reference/bvh-toolbox_repo"
    header, data = _read_pos_csv(ref / "walk01_pos.csv")
    assert _compare_bvhtoolbox(motion, header, data) <= 1e-4 * motion_height(motion)
    # local Euler angles: our decomposition of the stored rotations gives the same angles
    header, rot = _read_pos_csv(ref / "walk01_rot.csv")
    fresh = motion.replace()  # drops the file provenance: angles are recomputed from quaternions
    layout, values = bvhio.motion_to_channels(fresh)
    col = {}
    c = 0
    for j, chans in enumerate(layout):
        for ch in chans:
            if ch.endswith("rotation"):
                col[f"{motion.skeleton.names[j]}.{ch[0].lower()}"] = values[:, c]
            c += 1
    for k, h in enumerate(header[1:], start=1):
        d = (col[h] - rot[:, k] + 180.0) % 360.0 - 180.0
        assert np.abs(d).max() < 1e-4, h


def test_hierarchy_matches_bvhtoolbox(shared_data):
    motion = animkit.load(shared_data / "bvh/bvh-toolbox/walk01.bvh")
    sk = motion.skeleton
    with open(shared_data / "reference/bvh-toolbox_repo/walk01_hierarchy.csv", newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    joints = [r for r in rows if not r[0].strip().endswith("_End")]
    assert [r[0].strip() for r in joints] == list(sk.names)
    for r in joints:
        j = sk.index(r[0].strip())
        parent = r[1].strip()
        assert (sk.names[sk.parents[j]] if sk.parents[j] >= 0 else "") == parent
        assert np.allclose([float(x) for x in r[2:5]], sk.offsets[j], atol=1e-5)


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("rel", BVH_FILES, ids=stem)
def test_read_write_read_round_trip(shared_data, tmp_path, rel):
    a = animkit.load(shared_data / rel)
    out = tmp_path / "out.bvh"
    animkit.save(a, out)
    b = animkit.load(out)
    sa, sb = a.skeleton, b.skeleton
    assert sa.names == sb.names
    assert np.array_equal(sa.parents, sb.parents)
    assert np.array_equal(sa.offsets, sb.offsets)  # shortest-repr floats: exact
    assert [j.channels for j in sa.joints] == [j.channels for j in sb.joints]
    assert sa.end_site_names == sb.end_site_names
    assert np.array_equal(sa.end_site_parents, sb.end_site_parents)
    assert np.array_equal(sa.end_site_offsets, sb.end_site_offsets)
    assert a.frame_time == b.frame_time
    va, vb = a.source.channel_values, b.source.channel_values
    assert va.shape == vb.shape
    assert np.abs(va - vb).max(initial=0.0) <= 1e-6
    assert np.allclose(a.joint_positions(), b.joint_positions(), atol=1e-6 * motion_height(a))


@pytest.mark.parametrize("rel", BVH_FILES[::4], ids=stem)
def test_round_trip_without_provenance(shared_data, tmp_path, rel):
    """A motion with no file angles to follow (e.g. computed) still writes the same poses."""
    a = animkit.load(shared_data / rel).replace()
    assert a.source is None
    out = tmp_path / "out.bvh"
    animkit.save(a, out)
    b = animkit.load(out)
    assert np.allclose(a.joint_positions(), b.joint_positions(), atol=1e-6 * motion_height(a))


def test_rotation_order_option(tmp_path):
    motion = animkit.load("builtin:walk")
    out = tmp_path / "zyx.bvh"
    animkit.save(motion, out, rotation_order="ZYX")
    again = animkit.load(out)
    assert all(
        j.rotation_channels == ("Zrotation", "Yrotation", "Xrotation")
        for j in again.skeleton.joints
    )
    assert np.allclose(again.joint_positions(), motion.joint_positions(), atol=1e-7)


# ----------------------------------------------------------------------------- dialects

SIMPLE = """HIERARCHY
ROOT Hips
{
  OFFSET 0 10 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 10 0 0 0 0 0 0 0
1 10 0 0 0 90 90 0 0
"""


def test_simple_file_semantics():
    m = bvhio.parse_bvh(SIMPLE)
    assert m.num_frames == 2 and m.frame_time == 0.5
    p = m.joint_positions()
    assert np.allclose(p[0], [[0, 10, 0], [0, 15, 0]])
    # frame 1: root yrot 90 (about Y), chest rot 90 about Z: chest bone unaffected in position
    assert np.allclose(p[1, 0], [1, 10, 0])
    es = m.end_site_positions()
    # chest Z 90: local +Y -> -X; then root Y 90: -X -> +Z
    assert np.allclose(es[1, 0], [1.0, 15.0, 3.0], atol=1e-12)


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_line_endings(eol):
    m = bvhio.parse_bvh(SIMPLE.replace("\n", eol).encode())
    assert m.num_frames == 2
    mixed = SIMPLE.replace("\n", "\r\n", 3)
    assert bvhio.parse_bvh(mixed).num_frames == 2


def test_whitespace_case_names_and_numbers():
    text = (
        SIMPLE.replace("ROOT Hips", "root mixamorig:Hips Left")
        .replace("JOINT Chest", "Joint Upper Chest:01")
        .replace("End Site", "end site Head_Top")
        .replace("  ", "\t")
        .replace("Frame Time: 0.5", "Frame Time:\t.5")
        .replace("Frames: 2", "FRAMES:\t2")
        .replace("1 10 0 0 0 90 90 0 0", "\t1e+000 1.0E1 -0 0 0 9.0e001 90 0 0 ")
    )
    m = bvhio.parse_bvh(text)
    assert m.skeleton.names == ("mixamorig:Hips Left", "Upper Chest:01")
    assert m.skeleton.end_site_names == ("Head_Top",)
    assert m.frame_time == 0.5
    assert np.allclose(m.root_positions[1], [1, 10, 0])


def test_leaf_without_end_site_and_multiple_roots():
    text = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 3 Xposition Yposition Zposition
  JOINT b
  {
    OFFSET 1 0 0
    CHANNELS 1 Zrotation
  }
}
ROOT c
{
  OFFSET 5 0 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
}
MOTION
Frames: 1
Frame Time: 0.1
0 0 0 90 7 8 9 0 0 0
"""
    m = bvhio.parse_bvh(text)
    sk = m.skeleton
    assert sk.roots == (0, 2)
    assert sk.num_end_sites == 0
    assert sk.joint("b").dof == "hinge"
    p = m.joint_positions()[0]
    assert np.allclose(p, [[0, 0, 0], [1, 0, 0], [7, 8, 9]])


def test_position_channels_replace_or_add():
    text = SIMPLE.replace(
        "CHANNELS 3 Zrotation Xrotation Yrotation",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ).replace(
        "0 10 0 0 0 0 0 0 0\n1 10 0 0 0 90 90 0 0",
        "0 10 0 0 0 0 0 2 0 0 0 0\n0 10 0 0 0 0 0 0 0 0 0 0",
    )
    rep = bvhio.parse_bvh(text)
    add = bvhio.parse_bvh(text, position_mode="add")
    assert np.allclose(rep.joint_positions()[:, 1], [[0, 12, 0], [0, 10, 0]])
    # add: the root adds its OFFSET too (0 10 0 + 0 10 0), the chest 0 5 0 + 0 2 0
    assert np.allclose(add.joint_positions()[:, 1], [[0, 27, 0], [0, 25, 0]])
    root_add = bvhio.parse_bvh(SIMPLE, position_mode="add")
    assert np.allclose(root_add.root_positions[0], [0, 20, 0])  # OFFSET + channel


def test_frame_count_mismatch_warns_and_uses_rows():
    with pytest.warns(AnimkitWarning, match="3 frames but 2 rows"):
        m = bvhio.parse_bvh(SIMPLE.replace("Frames: 2", "Frames: 3"))
    assert m.num_frames == 2
    with pytest.warns(AnimkitWarning, match="1 frames but 2 rows"):
        assert bvhio.parse_bvh(SIMPLE.replace("Frames: 2", "Frames: 1")).num_frames == 2


def test_truncated_last_row_is_dropped_with_warning():
    text = SIMPLE.rstrip("\n")[:-6]
    with pytest.warns(AnimkitWarning) as record:
        m = bvhio.parse_bvh(text)
    assert m.num_frames == 1
    messages = " | ".join(str(w.message) for w in record)
    assert "truncated" in messages and "2 frames but 1 rows" in messages


def test_duplicate_names_are_renamed():
    text = SIMPLE.replace("JOINT Chest", "JOINT Hips")
    with pytest.warns(AnimkitWarning, match="duplicate joint name"):
        m = bvhio.parse_bvh(text)
    assert m.skeleton.names == ("Hips", "Hips.001")


def test_duplicate_names_give_one_warning():
    """Regression: one warning line per duplicate joint (a flood for exported rigs with many
    joints called "bone"); now one line with the count."""
    n = 12
    lines = ["HIERARCHY"]
    for k in range(n):
        kw = "ROOT" if k == 0 else "JOINT"
        lines += [f"{kw} bone", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * n
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.1", " ".join(["0"] * 3 * n)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = bvhio.parse_bvh("\n".join(lines))
    assert len(caught) == 1, [str(w.message) for w in caught]
    assert f"{n - 1} duplicate joint names renamed" in str(caught[0].message)
    assert m.skeleton.names[:3] == ("bone", "bone.001", "bone.002")


def test_zero_frame_time_warns():
    with pytest.warns(AnimkitWarning, match="frame time is 0"):
        m = bvhio.parse_bvh(SIMPLE.replace("Frame Time: 0.5", "Frame Time: 0"))
    assert m.frame_time > 0


@pytest.mark.parametrize(
    "mutate, line, words",
    [
        (lambda s: s.replace("HIERARCHY", "HIERARCHIE"), 1, "expected HIERARCHY"),
        (lambda s: s.replace("  {\n    OFFSET 0 5 0", "    OFFSET 0 5 0"), 7, "expected '{'"),
        (lambda s: s.replace("OFFSET 0 5 0", "OFFSET 0 five 0"), 8, "expected a number"),
        (lambda s: s.replace("CHANNELS 3 Z", "CHANNELS 3 Q"), 9, "unknown channel"),
        (lambda s: s.replace("1 10 0 0 0 90 90 0 0", "1 10 0 0 0 90 x 0 0"), 20, "not a number"),
        (lambda s: s.replace("1 10 0 0 0 90 90 0 0", "1 10 0 0 0 90 90 0 0 5"), 20, "expected 9"),
        (lambda s: s.replace("0 10 0 0 0 0 0 0 0", "0 10 0 0 nan 0 0 0 0"), 19, "non-finite"),
        (lambda s: s.replace("Frame Time: 0.5", "Frame Time: abc"), 18, "frame time"),
        (lambda s: s.replace("Frames: 2", "Frames: -4"), 17, "frame count"),
        (lambda s: s.replace("MOTION", "MOTON"), None, "MOTION"),
        (lambda s: s.split("MOTION")[0].replace("}\n}", "}"), 14, "not closed"),
    ],
)
def test_errors_name_line_and_field(mutate, line, words):
    with pytest.raises(ParseError) as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bvhio.parse_bvh(mutate(SIMPLE), "x.bvh")
    err = info.value
    assert err.path == "x.bvh"
    assert words.lower() in str(err).lower()
    if line is not None:
        assert err.line == line, str(err)
    else:
        assert err.line is not None
    assert str(err).startswith("x.bvh, line")


def test_empty_and_binary_files():
    for data in (b"", b"   \n\n", b"\x00\x01\x02binary", bytes(range(256))):
        with pytest.raises(ParseError):
            bvhio.parse_bvh(data, "bad.bvh")


def test_missing_file_is_parse_error(tmp_path):
    with pytest.raises(ParseError, match="cannot read file"):
        animkit.load(tmp_path / "nope.bvh")


def test_scale_and_up_conversion():
    m = bvhio.parse_bvh(SIMPLE)
    p = m.joint_positions()
    s = animkit.editing.convert(m, scale=0.01)
    assert np.allclose(s.joint_positions(), 0.01 * p)
    z = animkit.editing.convert(m, up="z")  # treat the file as Z-up: its +Z becomes +Y
    conv = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
    assert np.allclose(z.joint_positions(), p @ conv.T)
    assert np.allclose(z.end_site_positions(), m.end_site_positions() @ conv.T)
    # the rest pose turns too: offsets are expressed in the new axes
    assert np.allclose(z.skeleton.offsets, m.skeleton.offsets @ conv.T)


def test_load_options_scale_up(shared_data):
    f = shared_data / "bvh/makehuman/walk1.bvh"
    raw = animkit.load(f)
    conv = animkit.load(f, scale=0.1, up="z")
    from animkit.info import estimate_body_size

    assert estimate_body_size(raw).up_axis == "z"
    size = estimate_body_size(conv)
    assert size.up_axis == "y" and 1.0 < size.height < 2.3 and size.unit == "m"


# ----------------------------------------------------------------------------- writing


def test_write_is_atomic(tmp_path, monkeypatch):
    out = tmp_path / "keep.bvh"
    out.write_text("old contents")
    m = bvhio.parse_bvh(SIMPLE)

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr("animkit.io._atomic.os.fsync", boom)
    with pytest.raises(OSError):
        animkit.save(m, out)
    assert out.read_text() == "old contents"
    assert os.listdir(tmp_path) == ["keep.bvh"]  # no temporary file left behind


def test_writer_does_not_modify_motion(tmp_path):
    m = animkit.load("builtin:idle")
    rot = m.rotations.copy()
    root = m.root_positions.copy()
    animkit.save(m, tmp_path / "a.bvh", rotation_order="XYZ")
    assert np.array_equal(m.rotations, rot) and np.array_equal(m.root_positions, root)


def test_written_text_is_standard(tmp_path):
    m = bvhio.parse_bvh(SIMPLE)
    text = bvhio.format_bvh(m)
    assert text.startswith("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0.0 10.0 0.0\n")
    assert "\nMOTION\nFrames: 2\nFrame Time: 0.5\n" in text
    assert "End Site" in text


@pytest.mark.parametrize("precision", [3, 6, 10])
def test_channel_value_formatting_keeps_significant_digits(precision):
    rng = np.random.default_rng(7)
    scales = np.array([1e-7, 1e-3, 0.5, 1.0, 9.99, 180.0, 7e4, 1e8])
    values = rng.normal(size=(200, len(scales))) * scales
    values[0] = [-0.0, 0.0, -1e-30, 0.5e-12, -0.4999, 1.0, 123.5, -99999999.0]
    values[:, 3] = 0.0  # an all-zero column
    text = bvhio._format_rows(values, precision)
    rows = text.splitlines()
    assert len(rows) == len(values) and text.endswith("\n")
    tokens = [t for r in rows for t in r.split(" ")]
    assert "-0" not in tokens and all(t and not t.endswith(".") for t in tokens)
    back = np.array([r.split(" ") for r in rows], dtype=float)
    peak = np.abs(values).max(axis=0)
    exponent = np.floor(np.log10(np.where(peak > 0, peak, 1.0)))
    step = 10.0 ** -np.clip(precision - 1 - exponent, 0, 12)
    assert np.all(np.abs(back - values) <= 0.5 * step * (1 + 1e-9))
    # magnitudes the compiled formatter does not take go through %g, same precision
    huge = np.array([[1e300, -2.5e12, 3.0]])
    assert np.allclose(
        np.array(bvhio._format_rows(huge, precision).split(), float),
        huge,
        rtol=10.0 ** (1 - precision),
        atol=0,
    )
    with pytest.raises(ValueError, match="precision"):
        bvhio._format_rows(values, 0)


# ------------------------------------------------ hierarchies from other writers (JOINT root)


def _joint_rooted(text: str) -> str:
    """The file as a common Python BVH writer writes it: the root as ``JOINT``, and every End
    Site as a leaf ``JOINT <parent>_End { OFFSET ... CHANNELS 0 }``."""
    import re

    text = text.replace("\r\n", "\n")
    text = re.sub(r"^(\s*)ROOT\b", r"\1JOINT", text, count=1, flags=re.M)
    lines = text.split("\n")
    out = []
    stack = []  # joint names of the open blocks
    i = 0
    while i < len(lines):
        ln = lines[i]
        s = ln.strip()
        if s.startswith("JOINT"):
            stack.append(s.split(None, 1)[1])
        if s.startswith("End Site"):
            pad = ln[: len(ln) - len(ln.lstrip())]
            block = []
            i += 1
            while lines[i].strip() != "}":
                block.append(lines[i].strip())
                i += 1
            offset = next(b for b in block if b.startswith("OFFSET"))
            out += [f"{pad}JOINT {stack[-1]}_End", f"{pad}{{", f"{pad}  {offset}"]
            out += [f"{pad}  CHANNELS 0", f"{pad}}}"]
            i += 1
            continue
        if s == "}" and stack:
            stack.pop()
        if s == "MOTION":
            out += lines[i:]
            break
        out.append(ln)
        i += 1
    return "\n".join(out)


@pytest.mark.parametrize(
    "rel, toolbox",
    [
        ("bvh/bvh-toolbox/walk01.bvh", "bvh-toolbox_repo/walk01_pos.csv"),
        (
            "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh",
            "bvh_world_positions_bvhtoolbox/test_mocapbank_pos.csv",
        ),
    ],
)
def test_joint_rooted_file_with_channel_less_leaves(shared_data, tmp_path, rel, toolbox):
    """Regression: a hierarchy starting with JOINT (leaves as CHANNELS 0 joints, no End Site)
    was rejected ("JOINT outside a joint's block"); it reads, warns, and matches Blender."""
    text = _joint_rooted((shared_data / rel).read_text())
    assert "ROOT" not in text and "End Site" not in text
    path = tmp_path / "joint_rooted.bvh"
    path.write_text(text)
    with pytest.warns(AnimkitWarning, match="starts with JOINT, not ROOT"):
        motion = animkit.load(path)
    ref = json.loads(
        (shared_data / "reference/bvh_world_positions_blender" / f"{stem(rel)}.json").read_text()
    )
    names = list(motion.skeleton.names)
    ours = motion.joint_positions()[ref["frames"]][:, [names.index(n) for n in ref["joints"]]]
    height = motion_height(motion)
    assert np.abs(ours - np.asarray(ref["positions"])).max() <= 1e-4 * height
    # the leaf joints sit where the End Sites were (bvh-toolbox's <parent>_End columns)
    header, data = _read_pos_csv(shared_data / "reference" / toolbox)
    cols = [h[:-2] for h in header[1::3]]
    ends = [n for n in cols if n.endswith("_End")]
    assert ends and set(ends) <= set(names)
    theirs = data[:, 1:].reshape(data.shape[0], -1, 3)[:, [cols.index(n) for n in ends]]
    ours = motion.joint_positions()[:, [names.index(n) for n in ends]]
    assert np.abs(ours - theirs).max() <= 1e-4 * height
    assert motion.skeleton.num_end_sites == 0


# ------------------------------------------------- writing angles that are not the file's own


def _sweep_motion(shared_data, frames=151):
    """walk01 (ZXY joints) with its RightArm sweeping X from 0 to 150 degrees (plus some Z and
    Y), and the root spinning a full turn about Y: rotations made with scipy."""
    from scipy.spatial.transform import Rotation

    src = animkit.load(shared_data / "bvh/bvh-toolbox/walk01.bvh")
    f = min(frames, src.num_frames)
    t = np.linspace(0.0, 1.0, f)
    sweep = np.stack([20 * np.sin(3 * t), 150 * t, 15 * np.cos(2 * t)], axis=1)  # Z, X, Y
    rots = np.array(src.rotations[:f])
    j = src.skeleton.index("RightArm")
    xyzw = Rotation.from_euler("ZXY", sweep, degrees=True).as_quat()
    rots[:, j] = xyzw[:, [3, 0, 1, 2]]
    spin = Rotation.from_euler("ZXY", np.stack([0 * t, 10 * t, 360 * t], 1), degrees=True)
    rots[:, 0] = spin.as_quat()[:, [3, 0, 1, 2]]
    motion = animkit.Motion(
        src.skeleton,
        rots,
        np.array(src.root_positions[:f]),
        src.frame_time,
        translations=None if src.translations is None else np.array(src.translations[:f]),
    )
    assert motion.source is None  # no file angles to reproduce
    return motion, j


def test_written_euler_curves_are_smooth_and_exact(shared_data, tmp_path):
    """Regression: past 90 degrees of X a ZXY joint was written with 180-degree jumps in Z and
    Y (np.unwrap fixes 360-degree wraps, not the (a+180, 180-b, c+180) branch switch)."""
    from scipy.spatial.transform import Rotation

    motion, j = _sweep_motion(shared_data)
    out = tmp_path / "sweep.bvh"
    animkit.save(motion, out)
    back = animkit.load(out)
    values = back.source.channel_values
    sk = back.skeleton
    col = 0
    for k, joint in enumerate(sk.joints):
        chans = list(joint.channels)
        rot = [c for c in chans if c.endswith("rotation")]
        cols = [col + i for i, c in enumerate(chans) if c.endswith("rotation")]
        col += len(chans)
        if len(rot) != 3:
            continue
        ang = values[:, cols]
        order = "".join(c[0] for c in rot)
        want = Rotation.from_quat(np.asarray(motion.rotations[:, k])[:, [1, 2, 3, 0]])
        # smooth: no frame-to-frame step above a few degrees more than the joint turned
        # (the sweep turns 1 degree a frame; a branch switch jumps 180)
        turned = np.degrees((want[1:] * want[:-1].inv()).magnitude())
        steps = np.abs(np.diff(ang, axis=0)).max(axis=1)
        assert np.all(steps <= np.maximum(5.0, 3.0 * turned)), (joint.name, steps.max())
        # exact: scipy's intrinsic rotations of the written angles are the motion's rotations
        got = Rotation.from_euler(order.upper(), ang, degrees=True)
        assert np.degrees((got * want.inv()).magnitude()).max() < 1e-3, joint.name
    # the swept joint's X angle runs on past 90 degrees to 150 (the case that used to flip)
    xcol = sum(len(jt.channels) for jt in sk.joints[:j]) + list(sk.joints[j].channels).index(
        "Xrotation"
    )
    assert values[-1, xcol] == pytest.approx(150.0, abs=1e-3)
