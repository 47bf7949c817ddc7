"""Offscreen rendering: PNG, contact sheet, GIF, MP4 and the HTML player."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from PIL import Image

import animkit
from animkit.cli import main
from animkit.data import load_character
from animkit.render import Renderer, RenderError, render_motion


def has_egl() -> bool:
    try:
        Renderer(32, 32).release()
        return True
    except RenderError:
        return False


needs_gl = pytest.mark.skipif(not has_egl(), reason="no EGL OpenGL context (install Mesa's EGL)")


def orange_pixels(img: np.ndarray) -> int:
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return int(((r - b > 60) & (r > g + 20) & (r > 90)).sum())


def blue_pixels(img: np.ndarray) -> int:
    r, b = img[..., 0].astype(int), img[..., 2].astype(int)
    return int(((b - r > 60) & (b > 120)).sum())


@needs_gl
def test_png_frame_and_sheet(tmp_path):
    char = load_character()
    walk = char.motion("walk").to_motion(30)
    out = tmp_path / "a.png"
    render_motion(walk, str(out), character=char, size=(320, 240), frames=[10])
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (240, 320, 3)
    assert orange_pixels(img) > 500  # the skinned body is drawn
    sheet = tmp_path / "s.png"
    render_motion(walk, str(sheet), character=char, size=(160, 120), sheet=6)
    assert Image.open(sheet).size[0] >= 2 * 160


@needs_gl
def test_skeleton_only_from_bvh(shared_data, tmp_path):
    out = tmp_path / "cmu.png"
    assert (
        main(
            [
                "render",
                str(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"),
                "-o",
                str(out),
                "--frames",
                "500",
                "--size",
                "320x240",
            ]
        )
        == 0
    )
    img = np.asarray(Image.open(out).convert("RGB"))
    assert blue_pixels(img) > 300  # bones
    # a different frame gives a different picture
    out2 = tmp_path / "cmu2.png"
    main(
        [
            "render",
            str(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"),
            "-o",
            str(out2),
            "--frames",
            "1500",
            "--size",
            "320x240",
        ]
    )
    assert np.abs(np.asarray(Image.open(out2).convert("RGB")).astype(int) - img).sum() > 0


@needs_gl
def test_gif_and_mp4(tmp_path):
    out = tmp_path / "w.gif"
    assert (
        main(
            [
                "render",
                "builtin:wave",
                "-o",
                str(out),
                "--size",
                "160x120",
                "--fps",
                "10",
                "--quiet",
            ]
        )
        == 0
    )
    gif = Image.open(out)
    assert gif.n_frames == 31
    mp4 = tmp_path / "w.mp4"
    assert (
        main(
            [
                "render",
                "builtin:idle",
                "-o",
                str(mp4),
                "--size",
                "160x120",
                "--fps",
                "10",
                "--quiet",
            ]
        )
        == 0
    )
    data = mp4.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 2000


def test_html_player_is_self_contained(tmp_path):
    out = tmp_path / "p.html"
    m = animkit.load("builtin:walk")
    assert main(["render", "builtin:walk", "-o", str(out)]) == 0
    html = out.read_text()
    assert "<script src" not in html and "http" not in html.split('<script id="data"')[0]
    data = json.loads(
        re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S).group(1)
    )
    assert data["joints"] == list(m.skeleton.names)
    assert np.allclose(data["positions"], m.joint_positions()[data["frames"]], atol=1e-4)


@needs_gl
def test_given_camera(tmp_path):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    base = ["render", "builtin:idle", "--frames", "0", "--size", "160x120"]
    assert main([*base, "-o", str(a), "--eye", "0,1.5,4", "--target", "0,1,0"]) == 0
    assert main([*base, "-o", str(b), "--eye", "4,1.5,0", "--target", "0,1,0"]) == 0
    ia, ib = (np.asarray(Image.open(p).convert("RGB")).astype(int) for p in (a, b))
    assert orange_pixels(ia) > 100 and orange_pixels(ib) > 100
    assert np.abs(ia - ib).sum() > 0
    assert main([*base, "-o", str(a), "--eye", "0,1,4"]) == 2


def test_render_errors(tmp_path, capsys):
    assert main(["render", "builtin:walk", "-o", str(tmp_path / "x.bmp")]) == 2
    assert "must be .png" in capsys.readouterr().err
    assert main(["render", "builtin:walk", "-o", str(tmp_path / "x.png"), "--size", "big"]) == 2
