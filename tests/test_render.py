"""Offscreen rendering: PNG, contact sheet, GIF, MP4 and the HTML player.

The pictures are checked against what a pinhole camera written here (gluLookAt +
gluPerspective) predicts for the joints and skin vertices, and by the colours the renderer is
documented to use, never against the renderer's own camera code.
"""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest
from PIL import Image, ImageSequence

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


def orange_pixels(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r - b > 60) & (r > g + 20) & (r > 90)


def blue_pixels(img: np.ndarray) -> np.ndarray:
    r, b = img[..., 0].astype(int), img[..., 2].astype(int)
    return (b - r > 60) & (b > 120)


def figure_pixels(img: np.ndarray) -> np.ndarray:
    """The character: saturated pixels (floor, sky and shadow are greys)."""
    a = img.astype(int)
    return (a.max(axis=-1) - a.min(axis=-1)) > 30


def bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    assert len(ys), "no pixel of the character"
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def pinhole(points, eye, target, width, height, fov=40.0, up=(0.0, 1.0, 0.0)):
    """Pixel coordinates (x right, y down) of world points, OpenGL conventions."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    cot = 1 / np.tan(np.radians(fov) / 2)
    proj = np.diag([cot * height / width, cot, -1.0, 0.0])
    proj[3, 2] = -1.0
    proj[2, 3] = -0.02
    p = np.asarray(points, float).reshape(-1, 3)
    clip = np.c_[p, np.ones(len(p))] @ (proj @ view).T
    ndc = clip[:, :2] / clip[:, 3:]
    return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]


def cam_args(eye, target) -> list[str]:
    return ["--eye=" + ",".join(map(str, eye)), "--target=" + ",".join(map(str, target))]


def read_png(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


def run(argv, capsys=None) -> str:
    rc = main(argv)
    err = capsys.readouterr().err if capsys is not None else ""
    assert rc == 0, err
    return err


@needs_gl
def test_png_frame_matches_the_projected_skin(tmp_path):
    """A given camera: the body's pixels cover the pinhole projection of the skin vertices."""
    char = load_character()
    walk = char.motion("walk").to_motion(30)
    out = tmp_path / "a.png"
    eye, target = np.array([1.2, 1.4, 3.5]), np.array([0.0, 0.9, 0.0])
    from animkit.render import Camera

    render_motion(
        walk, str(out), character=char, size=(320, 240), frames=[10], camera=Camera(eye, target)
    )
    img = read_png(out)
    assert img.shape == (240, 320, 3)
    verts = np.concatenate([v.reshape(-1, 3) for v in char.skin(walk[10])])
    px = pinhole(verts, eye, target, 320, 240)
    want = (*px.min(axis=0), *px.max(axis=0))
    got = bbox(figure_pixels(img))
    assert np.allclose(got, want, atol=3), (got, want)
    assert orange_pixels(img).sum() > 0.5 * figure_pixels(img).sum()  # the body's colour
    sheet = tmp_path / "s.png"
    render_motion(walk, str(sheet), character=char, size=(160, 120), sheet=6)
    # 6 frames in a grid of 3 x 2 cells of 160x120, each with the body in it
    grid = read_png(sheet)
    assert grid.shape == (240, 480, 3)
    for r in range(2):
        for c in range(3):
            cell = grid[r * 120 : (r + 1) * 120, c * 160 : (c + 1) * 160]
            x0, y0, x1, y1 = bbox(orange_pixels(cell))
            assert y1 - y0 > 0.5 * 120 and x0 > 0 and y0 > 0 and x1 < 159 and y1 < 119


@needs_gl
def test_skeleton_only_from_bvh(shared_data, tmp_path, capsys):
    """Bones are drawn where the pinhole camera puts the joints, frame by frame."""
    path = str(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    motion = animkit.load(path)
    pos = np.concatenate([motion.joint_positions(), motion.end_site_positions()], axis=1)
    boxes = []
    for frame in (500, 1500):
        target = pos[frame].mean(axis=0)
        eye = target + np.array([30.0, 12.0, 45.0])  # the actor is about 27 units tall
        out = tmp_path / f"cmu{frame}.png"
        cam = cam_args(eye, target)
        run(["render", path, "-o", str(out), "--frames", str(frame), "--size", "320x240", *cam])
        img = read_png(out)
        got = bbox(blue_pixels(img) | figure_pixels(img))
        px = pinhole(pos[frame], eye, target, 320, 240)
        want = (*px.min(axis=0), *px.max(axis=0))
        # the bones' and joints' thickness reaches a few pixels beyond the centres
        assert all(g <= w + 2 for g, w in zip(got[:2], want[:2], strict=True)), (got, want)
        assert all(g >= w - 2 for g, w in zip(got[2:], want[2:], strict=True)), (got, want)
        assert np.allclose(got, want, atol=6), (got, want)
        boxes.append(got)
    assert boxes[0] != boxes[1]


def frames_of(path) -> list[np.ndarray]:
    return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(path))]


@needs_gl
def test_gif_and_mp4(tmp_path, capsys):
    out = tmp_path / "w.gif"
    run(["render", "builtin:wave", "-o", str(out), "--size", "160x120", "--fps", "10", "--quiet"])
    wave = animkit.load("builtin:wave")
    gif = frames_of(out)
    assert len(gif) == int(np.floor(wave.duration * 10 + 1e-9)) + 1
    assert all(orange_pixels(f).sum() > 300 for f in gif)
    assert Image.open(out).info["duration"] == 100  # ms per frame at 10 fps
    mp4 = tmp_path / "w.mp4"
    run(["render", "builtin:idle", "-o", str(mp4), "--size", "160x120", "--fps", "10", "--quiet"])
    data = mp4.read_bytes()
    assert data[4:8] == b"ftyp"
    import imageio.v2 as imageio

    idle = animkit.load("builtin:idle")
    with imageio.get_reader(str(mp4), format="FFMPEG") as rd:
        video = [np.asarray(f) for f in rd]
    assert len(video) == int(np.floor(idle.duration * 10 + 1e-9)) + 1
    assert all(f.shape == (120, 160, 3) and orange_pixels(f).sum() > 300 for f in video)


FOLLOW_FILES = [
    "bvh/bandai_namco/dataset-2_run_normal_001.bvh",  # starts 5 m away and runs in
    "bvh/bandai_namco/dataset-1_walk_normal_002.bvh",
    "bvh/cmu_cgspeed_delfem2/walk.bvh",  # walks 5 heights across
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",  # 9 s walking a figure eight
    "bvh/makehuman/zombieWalk1.bvh",  # Z-up, decimetres
]
FOLLOW_ARGS = ["--size", "160x120", "--fps", "8", "--quiet"]


@needs_gl
@pytest.mark.parametrize("rel", FOLLOW_FILES)
def test_follow_camera_keeps_the_character_large_in_every_frame(shared_data, tmp_path, rel):
    out = tmp_path / "f.gif"
    assert main(["render", str(shared_data / rel), "-o", str(out), *FOLLOW_ARGS]) == 0
    for k, img in enumerate(frames_of(out)):
        x0, y0, x1, y1 = bbox(figure_pixels(img))
        h, w = img.shape[:2]
        assert x0 > 0 and y0 > 0 and x1 < w - 1 and y1 < h - 1, (k, (x0, y0, x1, y1))
        assert y1 - y0 + 1 >= h / 4, (k, (x0, y0, x1, y1))


@needs_gl
def test_fixed_camera_frames_the_whole_clip(shared_data, tmp_path):
    """--camera fixed: one camera for every frame (the floor stays put); follow moves."""
    src = str(shared_data / "bvh/bandai_namco/dataset-2_run_normal_001.bvh")
    fixed, follow = tmp_path / "fixed.gif", tmp_path / "follow.gif"
    assert main(["render", src, "-o", str(fixed), "--camera", "fixed", *FOLLOW_ARGS]) == 0
    assert main(["render", src, "-o", str(follow), *FOLLOW_ARGS]) == 0
    a, b = frames_of(fixed), frames_of(follow)
    assert len(a) == len(b) > 10
    # the character's box moves across the fixed view; it stays put in the followed one
    ca = np.array([np.mean(np.array(bbox(figure_pixels(f))).reshape(2, 2), axis=0) for f in a])
    cb = np.array([np.mean(np.array(bbox(figure_pixels(f))).reshape(2, 2), axis=0) for f in b])
    assert np.ptp(ca, axis=0).max() > 3 * np.ptp(cb, axis=0).max()
    with pytest.raises(SystemExit):
        main(["render", src, "-o", str(fixed), "--camera", "orbit"])


@needs_gl
def test_z_up_file_stands_upright_without_flags(shared_data, tmp_path, capsys):
    src = str(shared_data / "bvh/makehuman/zombieWalk1.bvh")
    motion = animkit.load(src)
    out = tmp_path / "z.png"
    err = run(["render", src, "-o", str(out), "--frames", "0", "--size", "240x240"], capsys)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Z-up" in lines[0] and "--up" in lines[0], err
    x0, y0, x1, y1 = bbox(figure_pixels(read_png(out)))
    # upright: as tall in the picture as the head is above the feet (Z in the file)
    pos = motion.joint_positions()[0]
    height = np.ptp(pos[:, 2])
    assert height > 1.5 * max(np.ptp(pos[:, 0]), np.ptp(pos[:, 1]))
    assert (y1 - y0) > 1.5 * (x1 - x0)
    # --up y draws the file's axes as they are: lying along the floor, and nothing said
    err = run(
        ["render", src, "-o", str(out), "--frames", "0", "--size", "240x240", "--up", "y"], capsys
    )
    assert "Z-up" not in err
    x0, y0, x1, y1 = bbox(figure_pixels(read_png(out)))
    assert (y1 - y0) < (x1 - x0)


@needs_gl
def test_static_root_is_not_drawn_as_a_bone(shared_data, tmp_path, capsys):
    """Bandai's joint_Root stays on the ground at the origin while Hips runs in from 5 m: no
    bone between them (the old renderer drew a 5 m stick across the floor)."""
    src = str(shared_data / "bvh/bandai_namco/dataset-2_run_normal_001.bvh")
    motion = animkit.load(src)
    names = list(motion.skeleton.names)
    root, hips = names.index("joint_Root"), names.index("Hips")
    pos = motion.joint_positions()[0]
    assert np.linalg.norm(pos[hips] - pos[root]) > 300  # cm
    eye = pos[root] + np.array([600.0, 250.0, -250.0])
    target = 0.5 * (pos[root] + pos[hips])
    out = tmp_path / "b.png"
    cam = cam_args(eye, target)
    run(["render", src, "-o", str(out), "--frames", "0", "--size", "320x240", *cam], capsys)
    img = read_png(out)
    mask = blue_pixels(img) | figure_pixels(img)
    # pixels along the middle 60% of the root -> hips segment, with a small neighbourhood
    t = np.linspace(0.2, 0.8, 40)[:, None]
    seg = pinhole(pos[root] + t * (pos[hips] - pos[root]), eye, target, 320, 240)
    hits = 0
    for x, y in np.round(seg).astype(int):
        hits += int(mask[max(y - 2, 0) : y + 3, max(x - 2, 0) : x + 3].any())
    assert hits == 0
    # and the body itself is drawn where the camera puts its joints
    body = [j for j in range(len(names)) if j != root]
    px = pinhole(pos[body], eye, target, 320, 240)
    got = bbox(mask)
    assert np.allclose(got, (*px.min(axis=0), *px.max(axis=0)), atol=12)


def test_html_player_is_self_contained(tmp_path, capsys):
    out = tmp_path / "p.html"
    m = animkit.load("builtin:walk")
    run(["render", "builtin:walk", "-o", str(out)], capsys)
    html = out.read_text()
    assert "<script src" not in html and "http" not in html.split('<script id="data"')[0]
    data = json.loads(
        re.search(r'<script id="data" type="application/json">(.*?)</script>', html, re.S).group(1)
    )
    assert data["joints"] == list(m.skeleton.names)
    assert np.allclose(data["positions"], m.joint_positions()[data["frames"]], atol=1e-4)
    assert data["follow"] is True
    # every parent -> child link of the built-in skeleton is a bone
    par = m.skeleton.parents
    assert sorted(map(tuple, data["links"])) == sorted(
        (int(par[j]), j) for j in range(len(par)) if par[j] >= 0
    )


def test_html_player_of_z_up_and_static_root(shared_data, tmp_path, capsys):
    src = str(shared_data / "bvh/makehuman/zombieWalk1.bvh")
    out = tmp_path / "z.html"
    err = run(["render", src, "-o", str(out)], capsys)
    assert "Z-up" in err
    data = json.loads(
        re.search(
            r'<script id="data" type="application/json">(.*?)</script>', out.read_text(), re.S
        ).group(1)
    )
    raw = animkit.load(src).joint_positions()[data["frames"]]
    # (x, y, z) -> (x, z, -y): the file's +Z is drawn up
    assert np.allclose(
        data["positions"], np.stack([raw[..., 0], raw[..., 2], -raw[..., 1]], -1), atol=1e-4
    )
    src = str(shared_data / "bvh/bandai_namco/dataset-2_run_normal_001.bvh")
    run(["render", src, "-o", str(out)], capsys)
    data = json.loads(
        re.search(
            r'<script id="data" type="application/json">(.*?)</script>', out.read_text(), re.S
        ).group(1)
    )
    root = data["joints"].index("joint_Root")
    assert all(root not in link for link in data["links"]) and root not in data["body"]


@needs_gl
def test_given_camera(tmp_path, capsys):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    base = ["render", "builtin:idle", "--frames", "0", "--size", "160x120"]
    char = load_character()
    verts = np.concatenate([v.reshape(-1, 3) for v in char.skin(animkit.load("builtin:idle")[0])])
    for path, eye in ((a, (0, 1.5, 4)), (b, (4, 1.5, 0))):
        run([*base, "-o", str(path), "--eye", ",".join(map(str, eye)), "--target", "0,1,0"], capsys)
        px = pinhole(verts, eye, (0, 1, 0), 160, 120)
        got = bbox(figure_pixels(read_png(path)))
        assert np.allclose(got, (*px.min(axis=0), *px.max(axis=0)), atol=3), (got, px)
    assert main([*base, "-o", str(a), "--eye", "0,1,4"]) == 2


def test_render_errors(tmp_path, capsys):
    assert main(["render", "builtin:walk", "-o", str(tmp_path / "x.bmp")]) == 2
    assert "must be .png" in capsys.readouterr().err
    assert main(["render", "builtin:walk", "-o", str(tmp_path / "x.png"), "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err
    with pytest.raises(RenderError, match="up axis"):
        render_motion(animkit.load("builtin:walk"), str(tmp_path / "x.html"), up="w")
    with pytest.raises(RenderError, match="camera mode"):
        render_motion(animkit.load("builtin:walk"), str(tmp_path / "x.html"), camera_mode="orbit")


@needs_gl
@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_every_output_gets_the_umask_mode(tmp_path, umask):
    """PNG, GIF, MP4 and HTML: the mode a new file gets under the umask (the MP4 was 0600)."""
    old = os.umask(umask)
    try:
        probe = tmp_path / "probe"
        probe.write_bytes(b"")  # what open() gives a normal file under this umask
        want = probe.stat().st_mode & 0o777
        assert want == 0o666 & ~umask
        for ext in ("png", "gif", "mp4", "html"):
            out = tmp_path / f"o.{ext}"
            assert (
                main(
                    [
                        "render",
                        "builtin:idle",
                        "-o",
                        str(out),
                        "--size",
                        "64x48",
                        "--fps",
                        "5",
                        "--quiet",
                    ]
                )
                == 0
            )
            assert out.stat().st_mode & 0o777 == want, (ext, oct(out.stat().st_mode))
    finally:
        os.umask(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["probe", "o.png", "o.gif", "o.mp4", "o.html"]
    )


@needs_gl
def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "o.mp4"
    out.write_bytes(b"old")
    os.chmod(out, 0o640)
    import imageio.v2 as imageio

    def broken(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(imageio, "get_writer", broken)
    with pytest.raises(OSError, match="disk full"):
        render_motion(animkit.load("builtin:idle"), str(out), size=(64, 48), fps=5, progress=False)
    assert out.read_bytes() == b"old" and os.listdir(tmp_path) == ["o.mp4"]
    monkeypatch.undo()
    render_motion(animkit.load("builtin:idle"), str(out), size=(64, 48), fps=5, progress=False)
    assert out.read_bytes()[4:8] == b"ftyp"
    assert out.stat().st_mode & 0o777 == 0o640  # a replaced file keeps its mode


def glb_document(path) -> tuple[dict, bytes]:
    """The JSON and BIN chunks of a .glb, read here (not by animkit's loader)."""
    import struct

    raw = open(path, "rb").read()
    (n,) = struct.unpack("<I", raw[12:16])
    return json.loads(raw[20 : 20 + n]), raw[20 + n + 8 :]


def srgb(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def hsv(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue (degrees), saturation, value of ``(N, 3)`` uint8 colours."""
    a = rgb.astype(float) / 255
    mx, mn = a.max(-1), a.min(-1)
    d = np.where(mx - mn > 0, mx - mn, 1)
    r, g, b = a[:, 0], a[:, 1], a[:, 2]
    h = np.where(mx == r, (g - b) / d % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    return 60 * h, (mx - mn) / np.maximum(mx, 1e-9), mx


def silhouette(verts, faces, eye, target, width, height, erode=2) -> np.ndarray:
    """Pixels covered by the projected triangles, shrunk by ``erode`` pixels."""
    from PIL import ImageDraw, ImageFilter

    px = pinhole(verts, eye, target, width, height)
    im = Image.new("L", (width, height), 0)
    draw = ImageDraw.Draw(im)
    for tri in faces:
        draw.polygon([tuple(px[i]) for i in tri], fill=255)
    if erode:
        im = im.filter(ImageFilter.MinFilter(2 * erode + 1))
    return np.asarray(im) > 0


def posed_mesh(path):
    char = animkit.load(path)
    clip = char.motions[0]
    pose = clip.posture_at(0.0) if hasattr(clip, "posture_at") else clip.to_motion(30)[0]
    sm = char.meshes[0]
    verts = char.skin(pose)[0]
    return char, sm.mesh, verts


def camera_for(verts) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    size = np.linalg.norm(hi - lo)
    target = (lo + hi) / 2
    return target + size * np.array([0.9, 0.45, 1.3]), target


@needs_gl
def test_fox_is_drawn_with_its_texture(shared_data, tmp_path, capsys):
    path = shared_data / "gltf/khronos_via_bevy/Fox.glb"
    doc, blob = glb_document(path)
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    start = view.get("byteOffset", 0)
    import io

    texture = np.asarray(
        Image.open(io.BytesIO(blob[start : start + view["byteLength"]])).convert("RGB")
    )
    _, mesh, verts = posed_mesh(path)
    # the texture's colours over the fox's surface (at its vertices' UVs, top-left origin)
    th, tw = texture.shape[:2]
    uv = mesh.uvs
    texels = texture[
        np.clip((uv[:, 1] * th).astype(int), 0, th - 1),
        np.clip((uv[:, 0] * tw).astype(int), 0, tw - 1),
    ]
    h_t, s_t, v_t = hsv(texels)
    white_t = np.mean((s_t < 0.15) & (v_t > 0.6))
    hue_t = np.median(h_t[s_t > 0.4])
    assert white_t > 0.15  # white fur: the built-in orange has none
    eye, target = camera_for(verts)
    out = tmp_path / "fox.png"
    cam = cam_args(eye, target)
    run(["render", str(path), "-o", str(out), "--frames", "0", "--size", "320x240", *cam], capsys)
    img = read_png(out)
    inside = silhouette(verts, mesh.faces, eye, target, 320, 240)
    assert inside.sum() > 2000
    h, s, v = hsv(img[inside])
    # from this side little of the white belly and chin shows, but some does (the built-in
    # colour has saturation 0.63 everywhere), and the fur's orange is the texture's
    white = np.mean((s < 0.15) & (v > 0.6))
    assert white > 0.005, (white, white_t)
    assert abs(np.median(h[s > 0.4]) - hue_t) < 5, (np.median(h[s > 0.4]), hue_t)


@needs_gl
def test_base_colour_factor(shared_data, tmp_path, capsys):
    """RiggedSimple has no texture, only baseColorFactor (linear): drawn as its sRGB colour."""
    path = shared_data / "gltf/khronos_via_delfem2/RiggedSimple.glb"
    doc, _ = glb_document(path)
    factor = doc["materials"][0]["pbrMetallicRoughness"]["baseColorFactor"][:3]
    want = srgb(factor)
    _, mesh, verts = posed_mesh(path)
    eye, target = camera_for(verts)
    out = tmp_path / "simple.png"
    cam = cam_args(eye, target)
    run(["render", str(path), "-o", str(out), "--frames", "0", "--size", "240x240", *cam], capsys)
    px = read_png(out)[silhouette(verts, mesh.faces, eye, target, 240, 240)].astype(float)
    assert len(px) > 1000
    px = px[px.max(axis=1) < 250]  # shading scales all channels alike until one clips
    ratio = np.median(px / px.max(axis=1, keepdims=True), axis=0)
    assert np.allclose(ratio, want / want.max(), atol=0.04), (ratio, want / want.max())


@pytest.mark.skipif(
    __import__("animkit.viewer.browser", fromlist=["x"]).chromium_path() is None,
    reason="needs Debian's chromium",
)
@pytest.mark.parametrize(
    "rel", ["bvh/cmu_cgspeed_delfem2/walk.bvh", "bvh/bandai_namco/dataset-2_run_normal_001.bvh"]
)
def test_html_player_follows_the_character(shared_data, tmp_path, capsys, rel):
    """In a browser, at five moments, the bones lie inside the canvas and span a quarter of
    its height (the old page framed the whole path: a tiny figure)."""
    from playwright.sync_api import sync_playwright

    from animkit.viewer.browser import launch_chromium

    out = tmp_path / "p.html"
    run(["render", str(shared_data / rel), "-o", str(out), "--fps", "10"], capsys)
    errors = []
    with sync_playwright() as p:
        browser = launch_chromium(p)
        try:
            page = browser.new_page(viewport={"width": 900, "height": 700})
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(out.as_uri())
            n = int(page.evaluate("D.frames.length"))
            for k in np.linspace(0, n - 1, 5).round().astype(int):
                page.evaluate(f"slider.value = {k}; slider.oninput();")
                shot = page.locator("#c").screenshot()
                img = np.asarray(Image.open(__import__("io").BytesIO(shot)).convert("RGB"))
                x0, y0, x1, y1 = bbox(blue_pixels(img))
                h, w = img.shape[:2]
                assert x0 > 0 and y0 > 0 and x1 < w - 1 and y1 < h - 1, (k, (x0, y0, x1, y1))
                assert y1 - y0 >= h / 4, (k, (x0, y0, x1, y1), h)
        finally:
            browser.close()
    assert not errors
