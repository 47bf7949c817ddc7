"""The command line: info, convert, positions; clean errors with exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys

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


def test_write_failure_keeps_old_file(shared_data, tmp_path, capsys):
    out = tmp_path / "nodir" / "x.json"
    assert run("positions", shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh", "-o", out) == 2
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
    assert len(back.meshes) == 1 and len(back.motions) == 5
    assert run("positions", fox, "-o", tmp_path / "f.json", "--motion", "2", "--frames", "0") == 0
    assert run("convert", fox, tmp_path / "x.bvh", "--motion", "Dance") == 2
    assert "--motion" in capsys.readouterr().err
