"""The command line: info, convert, positions; clean errors with exit status 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import animkit
from animkit.cli import main


def run(*args):
    return main([str(a) for a in args])


def test_info(shared_data, capsys):
    assert run("info", shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh") == 0
    out = capsys.readouterr().out
    for words in (
        "31 joints",
        "2752",
        "0.0083333 s",
        "120 fps",
        "22.92",
        "CMU/ASF units",
        "Zrotation Yrotation Xrotation",
        "LeftUpLeg",
        "warnings:   none",
    ):
        assert words in out, words


def test_info_reports_warnings_and_up_axis(shared_data, tmp_path, capsys):
    text = (shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh").read_text()
    bad = tmp_path / "short.bvh"
    bad.write_text(text.replace("Frames: 120", "Frames: 130"))
    assert run("info", bad) == 0
    assert "130 frames but 120 rows" in capsys.readouterr().out
    assert run("info", shared_data / "bvh/makehuman/walk1.bvh") == 0
    assert "convert with --up z" in capsys.readouterr().out


def test_info_builtin_and_amc(shared_data, capsys):
    assert run("info", "builtin:walk", shared_data / "asf_amc/cmu/01_01.amc") == 0
    out = capsys.readouterr().out
    assert "pelvis" in out and "metres" in out and "lfemur" in out and "2751" in out


def test_convert(shared_data, tmp_path, capsys):
    src = shared_data / "bvh/bvh-toolbox/walk01.bvh"
    out = tmp_path / "walk_m.bvh"
    assert run("convert", src, out, "--scale", 0.01, "--fps", 48, "--rotation-order", "XYZ") == 0
    a = animkit.load(src)
    b = animkit.load(out)
    assert b.fps == pytest.approx(48)
    assert b.skeleton.joints[1].rotation_channels == ("Xrotation", "Yrotation", "Zrotation")
    assert np.allclose(b.joint_positions()[::2], 0.01 * a.joint_positions(), atol=1e-6)
    z = tmp_path / "y_up.bvh"
    assert (
        run("convert", shared_data / "bvh/makehuman/walk1.bvh", z, "--up", "z", "--scale", 0.1) == 0
    )
    assert run("convert", shared_data / "asf_amc/cmu/01_01.amc", tmp_path / "amc.bvh") == 0
    assert animkit.load(tmp_path / "amc.bvh").num_frames == 2751


def test_positions_json_csv_npz(shared_data, tmp_path):
    src = shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"
    m = animkit.load(src)
    pos = m.joint_positions()
    j = tmp_path / "p.json"
    assert run("positions", src, "-o", j, "--frames", "0,10,20") == 0
    doc = json.loads(j.read_text())
    assert doc["joints"] == list(m.skeleton.names) and doc["frames"] == [0, 10, 20]
    assert np.allclose(doc["positions"], pos[[0, 10, 20]])
    c = tmp_path / "p.csv"
    assert run("positions", src, "-o", c, "--frames", "5:9", "--end-sites") == 0
    lines = c.read_text().splitlines()
    header = lines[0].split(",")
    assert header[:5] == ["frame", "time", "Hips.x", "Hips.y", "Hips.z"]
    assert "LeftToeBase_End.x" in header
    row = np.array(lines[1].split(","), dtype=float)
    assert row[0] == 5 and np.allclose(row[2:5], pos[5, 0])
    n = tmp_path / "p.npz"
    assert run("positions", src, "-o", n, "--scale", 0.05644) == 0
    z = np.load(n)
    assert z["positions"].shape == pos.shape and np.allclose(z["positions"], 0.05644 * pos)


@pytest.mark.parametrize(
    "args, words",
    [
        (["info", "missing.bvh"], "cannot read file"),
        (["positions", "{bad}", "-o", "x.json"], ", line 3"),
        (["positions", "{good}", "-o", "x.txt"], "must end in"),
        (["positions", "{good}", "-o", "x.json", "--frames", "0,999"], "out of range"),
        (["convert", "{good}", "x.fbx"], "cannot write"),
        (["info", "notes.txt"], "unknown file type"),
    ],
)
def test_errors_exit_2_without_traceback(shared_data, tmp_path, capsys, monkeypatch, args, words):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\nOFFSET 0 0 0\n")
    good = shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh"
    args = [a.replace("{bad}", str(bad)).replace("{good}", str(good)) for a in args]
    assert run(*args) == 2
    err = capsys.readouterr().err
    assert err.startswith("animkit: error: ") and words in err
    assert "Traceback" not in err


def test_subprocess_bad_file_message(tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_bytes(b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "animkit", "info", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        f"animkit: error: {bad}, line 4 (OFFSET): expected a number for OFFSET, got 'zero'"
    )


def test_write_failure_keeps_old_file(shared_data, tmp_path, capsys, monkeypatch):
    """An old output file survives a write that fails midway (half the bytes written), and
    no temporary file is left behind."""
    src = shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh"
    real_fdopen = os.fdopen
    for name in ("x.json", "x.bvh"):
        out = tmp_path / name
        old = b"old bytes \x00\x01 that must survive"
        out.write_bytes(old)

        def failing_fdopen(fd, mode="r", *a, **k):
            fh = real_fdopen(fd, mode, *a, **k)

            class Half:
                def __enter__(self):
                    return self

                def __exit__(self, *exc):
                    fh.close()
                    return False

                def write(self, data):
                    fh.write(data[: len(data) // 2])
                    fh.flush()
                    raise OSError(28, "No space left on device")

            return Half()

        monkeypatch.setattr("animkit.io._atomic.os.fdopen", failing_fdopen)
        cmd = ("positions", src, "-o", out) if name.endswith(".json") else ("convert", src, out)
        assert run(*cmd) == 2
        monkeypatch.undo()
        assert "No space left on device" in capsys.readouterr().err
        assert out.read_bytes() == old
    assert sorted(os.listdir(tmp_path)) == ["x.bvh", "x.json"]
    # no directory: a clear error, nothing written
    assert run("positions", src, "-o", tmp_path / "nodir" / "x.json") == 2
    assert "animkit: error:" in capsys.readouterr().err


def test_gltf_info_and_conversions(shared_data, tmp_path, capsys):
    fox = shared_data / "gltf/khronos_via_bevy/Fox.glb"
    assert run("info", fox, shared_data / "gltf/khronos_via_delfem2/CesiumMan.glb") == 0
    out = capsys.readouterr().out
    for words in (
        "glTF 2.0 (binary .glb)",
        "1728 vertices",
        "Walk: 0.7083 s",
        "3273 vertices",
        "renormalised",
        "up to 4 influences",
    ):
        assert words in out, words
    assert run("convert", fox, tmp_path / "walk.bvh", "--motion", "Walk") == 0
    bvh = animkit.load(tmp_path / "walk.bvh")
    assert bvh.fps == pytest.approx(24, rel=1e-4)  # the clip's own key spacing
    run_clip = animkit.load(fox).motion("Walk")
    rot, root, tr, sc = run_clip.sample_arrays(run_clip.key_times)
    ref = animkit.kinematics.joint_positions_arrays(bvh.skeleton, rot, root, tr, sc)
    assert np.abs(bvh.joint_positions() - ref).max() < 1e-4 * 80
    assert (
        run(
            "convert",
            shared_data / "bvh/bvh-toolbox/walk01.bvh",
            tmp_path / "w.glb",
            "--scale",
            0.01,
        )
        == 0
    )
    char = animkit.load(tmp_path / "w.glb")
    assert len(char.motions[0].key_times) == 101
    assert run("convert", "builtin:character", tmp_path / "humanoid.glb") == 0
    back = animkit.load(tmp_path / "humanoid.glb")
    assert len(back.meshes) == 1 and len(back.motions) == len(animkit.data.MOTION_NAMES)
    assert run("positions", fox, "-o", tmp_path / "f.json", "--motion", "2", "--frames", "0") == 0
    assert run("convert", fox, tmp_path / "x.bvh", "--motion", "Dance") == 2
    assert "--motion" in capsys.readouterr().err


# ------------------------------------------------------------------ info: up axis and units


def _dance_bvh(path, *, frames=12):
    """A Rokoko/Mixamo-preset-like 60-joint Y-up centimetre skeleton (root OFFSET 0 94 0)
    dancing with the spine bent forward and both arms reaching to the front (+Z)."""
    lines = ["HIERARCHY"]
    order = []  # (name, channels)

    def joint(name, offset, children, depth, root=False):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {offset[0]} {offset[1]} {offset[2]}")
        if root:
            lines.append(
                f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
            )
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        order.append(name)
        if children:
            for c in children:
                joint(*c, depth + 1)
        else:
            lines.append(f"{pad}  End Site")
            lines.append(pad + "  {")
            lines.append(f"{pad}    OFFSET 0 3 0")
            lines.append(pad + "  }")
        lines.append(pad + "}")

    def chain(names, step):
        node = None
        for n in reversed(names):
            node = (n, step, [node] if node else [])
        return node

    def arm(side, sx):
        fingers = [
            chain([f"{side}Hand{f}{k}" for k in range(1, 5)], (sx * 2.5, 0, 0))
            for f in ("Thumb", "Index", "Middle", "Ring", "Pinky")
        ]
        for i, f in enumerate(fingers):
            fingers[i] = (f[0], (sx * 8, 0, -4 + 2 * i), f[2])
        hand = (f"{side}Hand", (sx * 25, 0, 0), fingers)
        fore = (f"{side}ForeArm", (sx * 28, 0, 0), [hand])
        return (f"{side}Arm", (sx * 15, 0, 0), [fore])

    def leg(side, sx):
        toe = (f"{side}ToeBase", (0, -6, 12), [])
        foot = (f"{side}Foot", (0, -42, 0), [toe])
        knee = (f"{side}Leg", (0, -42, 0), [foot])
        return (f"{side}UpLeg", (sx * 9, -4, 0), [knee])

    head = ("Neck", (0, 8, 0), [("Head", (0, 10, 0), [])])
    spine = chain(["Spine", "Spine1", "Spine2"], (0, 12, 0))
    top = spine[2][0][2][0]  # Spine2
    top[2].extend([head, arm("Left", 1), arm("Right", -1)])
    joint("Hips", (0, 94, 0), [spine, leg("Left", 1), leg("Right", -1)], 0, root=True)
    assert len(order) == 60
    rows = []
    for f in range(frames):
        vals = {n: [0.0, 0.0, 0.0] for n in order}  # z, x, y
        vals["Spine"] = [0.0, 25.0 + 5 * np.sin(f), 0.0]  # bent forward
        vals["Spine1"] = [0.0, 15.0, 0.0]
        vals["LeftArm"] = [10.0, 0.0, -90.0]  # reaching forward and up
        vals["RightArm"] = [-10.0, 0.0, 90.0]
        vals["LeftLeg"] = [0.0, 20.0, 0.0]
        vals["RightLeg"] = [0.0, 20.0, 0.0]
        row = [0.0, 94.0, 2.0 * f] + [v for n in order for v in vals[n]]
        rows.append(" ".join(f"{v:.4f}" for v in row))
    text = "\n".join(lines) + f"\nMOTION\nFrames: {frames}\nFrame Time: 0.0333333\n"
    path.write_text(text + "\n".join(rows) + "\n")
    return path


def test_info_dance_is_y_up_centimetres(tmp_path, capsys):
    """Regression: a Y-up cm 60-joint dance was called "Z-up, inches" and told to --up z."""
    f = _dance_bvh(tmp_path / "dance.bvh")
    assert run("info", f) == 0
    out = capsys.readouterr().out
    assert "up axis:    Y\n" in out
    assert "units:      centimetres" in out
    assert "--up" not in out
    assert run("info", "--json", f) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["up"] == "y" and doc["units"] == "cm"
    # the oracle: the head's height above the toes in the file's own numbers
    m = animkit.load(f)
    p = m.joint_positions()
    names = list(m.skeleton.names)
    assert np.all(p[:, names.index("Head"), 1] - p[:, names.index("LeftToeBase"), 1] > 100)


def test_info_mixamo_is_not_called_upside_down(shared_data, capsys):
    """Regression: test_freebvh (Y-up, cm) was reported as -Y with advice to convert."""
    assert run("info", shared_data / "bvh/mixamo_via_bvh-python/test_freebvh.bvh") == 0
    out = capsys.readouterr().out
    assert "up axis:    Y\n" in out and "--up" not in out and "centimetres" in out


# up axis and units as MANIFEST.md states them (units: None where it says "arbitrary")
MANIFEST_UP_UNITS = {
    "bvh/bvh-toolbox/walk01.bvh": ("y", "cm"),
    "bvh/cmu_cgspeed_delfem2/walk.bvh": ("y", "asf"),
    "bvh/fairmotion_synthetic/pfnn_hierarchy.bvh": ("y", "m"),
    "bvh/fairmotion_synthetic/sinusoidal.bvh": (None, None),
    "bvh/makehuman/walk1.bvh": ("z", "dm"),
    "bvh/makehuman/zombieWalk1.bvh": ("z", "dm"),
    "bvh/mixamo_via_bvh-python/test_freebvh.bvh": ("y", "cm"),
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh": ("y", "in"),
    "bvh/lafan1_resolved/Geno_stance.bvh": ("y", "cm"),
    "asf_amc/cmu/01_01.amc": ("y", "asf"),
    "gltf/khronos_via_delfem2/CesiumMan.glb": ("y", "m"),
}


@pytest.mark.parametrize("rel", list(MANIFEST_UP_UNITS))
def test_info_json(shared_data, rel, capsys):
    assert run("info", "--json", shared_data / rel) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert set(doc) == {"up", "height", "units", "frames", "fps", "joints"}
    assert (doc["up"], doc["units"]) == MANIFEST_UP_UNITS[rel]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", animkit.AnimkitWarning)
        obj = animkit.load(shared_data / rel)
    motion = obj if isinstance(obj, animkit.Motion) else obj.motions[0].to_motion(None)
    assert doc["frames"] == motion.num_frames
    assert doc["fps"] == pytest.approx(motion.fps)
    assert doc["joints"] == list(obj.skeleton.names)
    assert isinstance(doc["height"], float) and doc["height"] > 0


def test_info_json_several_files_and_unclear_up(shared_data, capsys):
    sin = shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh"
    assert run("info", "--json", sin, "builtin:walk") == 0
    docs = json.loads(capsys.readouterr().out)
    assert [d["up"] for d in docs] == [None, "y"]
    assert run("info", sin) == 0
    out = capsys.readouterr().out
    assert "unclear" in out and "--up" not in out


def test_info_advises_only_the_right_conversion(shared_data, tmp_path, capsys):
    """A Z-up file is told --up z, and converting with it gives a Y-up file."""
    src = shared_data / "bvh/makehuman/zombieWalk1.bvh"
    assert run("info", src) == 0
    assert "convert with --up z" in capsys.readouterr().out
    out = tmp_path / "y.bvh"
    assert run("convert", src, out, "--up", "z") == 0
    capsys.readouterr()
    assert run("info", "--json", out) == 0
    assert json.loads(capsys.readouterr().out)["up"] == "y"


def test_warnings_name_the_file_once(shared_data, capsys):
    # regression (fresh-clone trial): "warning: F: F: weights renormalised ..."
    from animkit.cli import main

    f = shared_data / "gltf/khronos_via_delfem2/CesiumMan.glb"
    assert main(["info", "--json", str(f), str(shared_data / "bvh/bvh-toolbox/walk01.bvh")]) == 0
    err = capsys.readouterr().err
    assert "weights renormalised" in err
    assert f"{f}: {f}:" not in err


def test_render_on_a_character_with_a_joint_map(shared_data, tmp_path, capsys):
    # regression (fresh-clone trial): `render --on` told users to pass mapping=, which the
    # command line could not do
    from animkit.cli import main

    f = str(shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh")
    out = tmp_path / "s.png"
    assert main(["render", f, "--on", "builtin:character", "-o", str(out)]) == 2
    assert "--map" in capsys.readouterr().err
    args = ["render", f, "--on", "builtin:character", "--map", "base=pelvis,child1=spine"]
    assert main([*args, "-o", str(out)]) == 0
    assert out.stat().st_size > 0
    assert main([*args[:-1], "base", "-o", str(out)]) == 2  # malformed map
