"""The viewer's server side: apps, playback, input, scene bookkeeping, messages, file safety (no
browser). Viewers here run without their loop thread (``threaded=False``): the test drives
``tick`` and runs the callbacks the GUI would queue, so an app's exception reaches the test."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from animkit import AnimkitError
from animkit.viewer.framework import App, Track, Viewer, pick_joint, timeline_svg
from animkit.viewer.library import MAX_UPLOAD_BYTES, Entry, Library, group_warnings
from conftest import free_port


def scene_nodes(viewer, prefix="") -> list[str]:
    """Names of the scene nodes the viser server holds (its own registry)."""
    return [n for n in viewer.server.scene._handle_from_node_name if n.startswith(prefix)]


def wxyz_to_rot(q):
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(np.concatenate([q[..., 1:], q[..., :1]], axis=-1).reshape(-1, 4))


# ---------------------------------------------------------------------- playback


def test_loop_plays_every_frame_once_per_cycle(make_viewer):
    """Regression: the timeline wrapped at duration + frame_time while the clip loops at its
    duration, so frames 0 and 1 were shown twice at every loop. Oracle: the file's own frames,
    frame k of the playback is frame k mod (N - 1) (the last frame closes the cycle)."""
    v = make_viewer(["builtin:walk"])
    motion = v.entries[0].motion
    n, ft = motion.num_frames, motion.frame_time
    v.seek(0.0)
    v.set_playing(True)
    player = v.app.players[0]
    worst = []
    for k in range(2 * (n - 1) + 3):
        rot = np.array(player.posture.rotations[1:])  # joints below the root
        want = motion.rotations[k % (n - 1), 1:]
        worst.append(np.abs(np.abs((rot * want).sum(-1)) - 1).max())
        v.tick(ft)
    assert max(worst) < 1e-9, int(np.argmax(worst))


def test_root_motion_carries_the_walk_forward(make_viewer):
    """Regression: the built-in walk jumped back 2.7 m at each loop. Oracle: the clip's own
    per-frame root steps; no step across the loop is larger than the largest within it."""
    v = make_viewer(["builtin:walk"])
    motion = v.entries[0].motion
    ft = motion.frame_time
    max_step = np.linalg.norm(np.diff(motion.root_positions[:, [0, 2]], axis=0), axis=1).max()
    player = v.app.players[0]
    roots = []
    for _ in range(int(2.5 * motion.duration / ft)):
        v.tick(ft)
        roots.append(player.posture.root_position.copy())
    steps = np.linalg.norm(np.diff(np.array(roots)[:, [0, 2]], axis=0), axis=1)
    assert steps.max() <= max_step * 1.01 + 1e-9
    travel = np.linalg.norm(roots[-1][[0, 2]] - roots[0][[0, 2]])
    assert travel > 1.5 * np.linalg.norm(
        motion.root_positions[-1, [0, 2]] - motion.root_positions[0, [0, 2]]
    )


def test_readout_and_step_buttons(make_viewer):
    v = make_viewer(["builtin:walk"])
    v.set_playing(False)
    v._on_playback_button("Step >>")
    v._on_playback_button("Step >>")
    v.refresh_readout()
    assert "frame 2 /" in v.readout.content and "paused" in v.readout.content
    v.press("P")
    assert "frame 1 /" in v.readout.content
    v.press("S")
    assert v.playing


def test_not_looping_stops_at_the_end(make_viewer):
    v = make_viewer(["builtin:walk"])
    v.set_loop(False)
    d = v.entries[0].motion.duration
    for _ in range(int(d * 30) + 10):
        v.tick(1 / 30)
    assert not v.playing
    assert v.app.clock()[0] == pytest.approx(d)


# ---------------------------------------------------------------------- scene bookkeeping


def test_removed_files_leave_the_scene(make_viewer, shared_data):
    """Regression: the mesh pool was keyed by id(entry) and never cleared, so every file ever
    loaded stayed in the scene. Oracle: the viser server's own node registry."""
    fox = shared_data / "gltf/khronos_via_bevy/Fox.glb"
    man = shared_data / "gltf/khronos_via_delfem2/CesiumMan.glb"
    v = make_viewer([str(fox), str(man)])
    v.clear_entries()
    v.tick(0.0)
    baseline = sorted(scene_nodes(v))
    for _ in range(3):
        for key in ("Fox.glb", "CesiumMan.glb", "builtin:walk"):
            v.library.allowed.setdefault("builtin:walk", "builtin:walk")
            v.open_file(key)
        for app in range(len(v.app_types)):
            v.switch_app(app)
            v.tick(0.1)
        v.switch_app(0)
        uids = {n.split("/")[2].split("_")[0] for n in scene_nodes(v, "/meshes/")}
        assert uids == {str(e.uid) for e in v.entries}  # the shown files' meshes only
        v.clear_entries()
        v.tick(0.0)
        assert sorted(scene_nodes(v)) == baseline
    assert not v.errors


def test_adding_a_file_keeps_the_others_playing(make_viewer, shared_data):
    """Incremental updates: a new file adds its character; the others keep their nodes."""
    v = make_viewer(["builtin:walk"])
    first = v.app.players[0]
    bones = v.server.scene.get_handle_by_name(f"/app/play{first.entry.uid}/bones")
    v.tick(0.5)
    v.library.allowed["sinusoidal.bvh"] = str(
        shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh"
    )
    v.open_file("sinusoidal.bvh")
    assert v.app.players[0] is first
    assert v.server.scene.get_handle_by_name(f"/app/play{first.entry.uid}/bones") is bones
    assert len(v.app.players) == 2
    v.skel_cb.value = False
    v._set_display()
    assert not bones.visible and v.app.players[0] is first
    assert not v.errors


def test_real_bones_only(make_viewer, shared_data):
    """Regression: the static joint_Root -> Hips link of the Bandai files was drawn as a long
    stray bone. Oracle: brute force, a link is a bone when its child's local translation never
    changes over the motion."""
    path = shared_data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh"
    v = make_viewer([str(path)])
    view = v.app.players[0].view
    m = v.entries[0].motion
    sk = m.skeleton
    local = m.local_translations()
    tol = 1e-6 * (1.0 + np.abs(local).max())
    rigid = [np.ptp(local[:, j], axis=0).max() < tol for j in range(len(sk))]
    expected = {(int(sk.parents[j]), j) for j in range(1, len(sk)) if rigid[j]}
    assert {tuple(map(int, link)) for link in view.links} == expected
    root, hips = sk.index("joint_Root"), sk.index("Hips")
    segs = np.asarray(v.server.scene.get_handle_by_name(f"{view.root}/bones").points)
    pos = view.positions.astype(np.float32)
    ends = {tuple(np.round(s, 5).ravel()) for s in segs}
    assert tuple(np.round(np.stack([pos[root], pos[hips]]), 5).ravel()) not in ends


def test_z_up_file_stands_upright(make_viewer, shared_data, capsys):
    """A Z-up file (MakeHuman) is turned upright by default, saying so in the page and the
    terminal; --up y keeps the file's axes. Oracle: the manifest says +Z up; head above feet."""
    path = shared_data / "bvh/makehuman/walk1.bvh"
    v = make_viewer([str(path)])
    out = capsys.readouterr().out
    assert "up axis detected as +z" in out
    assert "up axis detected as +z" in v.status.content
    m = v.entries[0].motion
    sk = m.skeleton
    pos = m.joint_positions()[0]
    head = next(i for i, n in enumerate(sk.names) if "head" in n.lower())
    foot = next(i for i, n in enumerate(sk.names) if "foot" in n.lower())
    assert pos[head, 1] - pos[foot, 1] > 0.8 * np.ptp(pos[:, 1])
    kept = make_viewer([str(path)], up="y").entries[0].motion.joint_positions()[0]
    assert kept[head, 2] - kept[foot, 2] > 0.8 * np.ptp(kept[:, 2])


# ---------------------------------------------------------------------- apps and input


class Boom(App):
    name = "boom"

    def step(self, dt):
        raise RuntimeError("boom in step")


def test_an_app_exception_is_reported(capsys):
    """Regression: the viewer test went through a path that swallowed exceptions. An app that
    raises is recorded, shown in the page and printed."""
    v = Viewer(Library([]), port=free_port(), test_mode=True, apps=[Boom], threaded=False)
    try:
        v.tick(0.1)
        assert v.errors and "boom in step" in v.errors[-1]
        assert "boom in step" in v.status.content
        assert "boom in step" in capsys.readouterr().err
    finally:
        v.stop()


def test_apps_run_and_switch(make_viewer, shared_data):
    v = make_viewer(
        [
            str(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"),
            str(shared_data / "gltf/khronos_via_bevy/Fox.glb"),
        ]
    )
    assert len(v.entries) == 2
    for k in range(len(v.app_types)):
        v.switch_app(k)
        for _ in range(3):
            v.tick(0.1)
        pts = v.app.framing_points()
        assert pts is not None and np.all(np.isfinite(pts))
    assert not v.errors
    v.switch_app("Skinning")
    assert v.app.entry.name in ("01_01.bvh", "Fox.glb")  # a skinned file is the subject
    assert v.app.entry.name == "Fox.glb"


def test_pick_joint_matches_brute_force():
    rng = np.random.default_rng(7)

    class V:
        positions = rng.normal(size=(40, 3))

    views = [V(), V()]
    views[1].positions = rng.normal(size=(30, 3)) + np.array([0.5, 0, 0])
    for _ in range(60):
        o = rng.normal(size=3) * 4
        target = views[rng.integers(2)].positions[rng.integers(30)] + rng.normal(size=3) * 0.02
        d = target - o
        got = pick_joint(views, o, d, radius=0.05)
        # brute force: march along the ray, first sample inside any sphere
        ts = np.linspace(0, 2 * np.linalg.norm(d), 8001)
        pts = o + ts[:, None] * (d / np.linalg.norm(d))
        best = None
        for vi, v in enumerate(views):
            dist = np.linalg.norm(pts[:, None] - v.positions[None], axis=2)
            inside = np.nonzero((dist <= 0.05).any(axis=1))[0]
            if len(inside) and (best is None or inside[0] < best[0]):
                best = (inside[0], vi, int(np.argmin(dist[inside[0]])))
        if best is None:
            assert got == (None, None)
        else:
            assert got[0] is views[best[1]] and got[1] == best[2]


def test_click_picks_a_joint_and_the_gizmo_turns_it(make_viewer):
    """Click a joint (a ray through it), then drag the gizmo by a known turn through the
    callbacks viser calls. Oracle: scipy's composition of the turn with the joint's world
    rotation at the grab."""
    v = make_viewer(["builtin:walk"])
    v.switch_app("Forward kinematics")
    v.set_playing(False)
    v.seek(0.4)
    app = v.app
    view = app.players[0].view
    j = view.entry.skeleton.index("left_forearm")
    eye = view.positions[j] + [0.3, 2.0, 3.0]
    v._on_scene_click(
        type(
            "E",
            (),
            {"ray_origin": eye, "ray_direction": view.positions[j] - eye, "screen_pos": (0.5, 0.5)},
        )
    )
    v.run_pending()
    assert app.picked is not None and app.picked[1] == j
    assert "left_forearm" in app.picked_md.content
    handle = app.gizmo.handle
    assert np.allclose(handle.position, view.positions[j])
    w0 = wxyz_to_rot(view.frames.quaternions[j])
    g0 = wxyz_to_rot(handle.wxyz)
    turn = Rotation.from_rotvec([0.0, 0.0, 0.7])
    for phase, g in (("start", g0), ("update", turn * g0), ("end", turn * g0)):
        q = g.as_quat().ravel()
        handle.wxyz = (q[3], q[0], q[1], q[2])
        for cb in handle._impl_aux.update_cb:  # what viser calls on a drag message
            cb(type("Ev", (), {"phase": phase})())
        v.run_pending()
    got = wxyz_to_rot(view.frames.quaternions[j])
    want = turn * w0
    assert (got.inv() * want).magnitude()[0] < 1e-6
    v.tick(0.2)  # the turn stays on while the motion plays
    v.press("X")
    assert not app.turns
    assert not v.errors


class Keys(App):
    name = "keys"
    keys = {"J": "jump"}  # noqa: RUF012

    def __init__(self, viewer):
        super().__init__(viewer)
        self.pressed = []

    def on_key(self, key):
        self.pressed.append(key)


def test_app_keys_are_routed_to_the_app():
    v = Viewer(Library([]), port=free_port(), test_mode=True, apps=[Keys], threaded=False)
    try:
        cmds = v._app_keys
        assert len(cmds) == 1
        for cb in cmds[0]._impl.trigger_cb:  # what viser calls on the hotkey
            cb(None)
        v.run_pending()
        assert v.app.pressed == ["J"]
        v.press("S")  # a viewer key still works
        assert not v.playing
    finally:
        v.stop()


def test_timeline_strip():
    """Rows, key ticks, spans and current-time lines where the time axis puts them."""
    import re

    tracks = [
        Track("walk", 2.0, 0.5, keys=(0.0, 1.0, 2.0), spans=((0.2, 0.6),)),
        Track("run", 1.0, 0.25),
    ]
    svg = timeline_svg(tracks, width=280)
    now = [float(x) for x in re.findall(r"class='now' x1='([\d.]+)'", svg)]
    keys = [float(x) for x in re.findall(r"class='key' x1='([\d.]+)'", svg)]
    label_w, w = 70, 280 - 70 - 4
    assert now == pytest.approx([label_w + w * 0.25, label_w + w * 0.125], abs=0.06)
    assert keys == pytest.approx([label_w, label_w + w / 2, label_w + w], abs=0.06)
    assert svg.count("class='span'") == 1


def test_timeline_in_the_page(make_viewer, shared_data):
    v = make_viewer(["builtin:walk", "builtin:wave"])
    v.tick(0.3)
    assert v.strip.content.count("class='now'") == 2
    assert "builtin:walk" in v.strip.content


# ---------------------------------------------------------------------- messages


def test_group_warnings():
    msgs = [f"mesh {k}: morph target 'm{k}' ignored" for k in range(12)] + [
        "weights of 210 vertices renormalised",
        "weights of 31 vertices renormalised",
        "unique",
    ]
    assert group_warnings(msgs) == [
        "mesh 0: morph target 'm0' ignored (x12)",
        "weights of 210 vertices renormalised (x2)",
        "unique",
    ]


def test_errors_stay_and_warnings_are_grouped(make_viewer, capsys):
    """Regression: a later "Loaded" replaced an earlier error; warnings were one long line."""
    v = make_viewer()
    v.open_file("missing.bvh")
    assert "could not open missing.bvh" in capsys.readouterr().err
    entry = v.library.open("builtin:wave")
    entry.warnings = [f"joint {k}: scale ignored" for k in range(21)]
    v.add_entry(entry)
    text = v.status.content
    assert "Could not open missing.bvh" in text and "Loaded **builtin:wave**" in text
    assert text.count("scale ignored") == 1 and "(x21)" in text


def test_upload_errors_show_no_server_paths(make_viewer):
    v = make_viewer()
    up = type(
        "U",
        (),
        {"name": "broken.bvh", "content": b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n"},
    )
    v.upload = type("H", (), {"value": up})()
    v._on_upload(None)
    text = v.status.content
    assert "Could not open broken.bvh" in text and "line 4" in text
    assert v.library.upload_dir not in text and tempfile.gettempdir() + os.sep not in text
    folder = v.library.upload_dir
    v.stop()
    assert not os.path.exists(folder)


def test_library_reads_only_named_files(tmp_path, shared_data):
    bvh = shared_data / "bvh/fairmotion_synthetic/sinusoidal.bvh"
    (tmp_path / "notes.txt").write_text("x")
    (tmp_path / "a.bvh").write_bytes(bvh.read_bytes())
    lib = Library([str(bvh)], str(tmp_path))
    assert set(lib.choices()) == {"sinusoidal.bvh", "a.bvh"}
    assert lib.open("a.bvh").motion.num_frames == 120
    with pytest.raises(AnimkitError, match="not one of the files"):
        lib.open("/etc/passwd")
    with pytest.raises(AnimkitError, match="upload limit"):
        lib.open_upload("big.bvh", b"x" * (MAX_UPLOAD_BYTES + 1))
    with pytest.raises(AnimkitError, match="can only open"):
        lib.open_upload("evil.sh", b"echo")
    entry = lib.open_upload("../../x/walk.bvh", bvh.read_bytes())
    assert entry.name == "walk.bvh (uploaded)"
    folder = lib.upload_dir
    lib.close()
    assert not os.path.exists(folder)


def test_builtin_default_scene(make_viewer):
    v = make_viewer()
    assert [e.name for e in v.entries] == ["builtin:walk"]
    assert v.entries[0].character is not None  # the skinned body
    assert "builtin:character" in v.library.choices()
    frames = v.app.players[0].view.frames
    assert np.all(np.isfinite(frames.positions))
    assert isinstance(v.entries[0], Entry)


def test_view_command_reports_bad_files_and_leaves_no_upload_folders(tmp_path):
    """Regression: `animkit view` with an unreadable file printed nothing in the terminal, and
    animkit-uploads-* folders stayed in the temp directory after the server exited."""
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "animkit",
            "view",
            str(bad),
            "--port",
            str(free_port()),
            "--test-mode",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        line = ""
        end = time.time() + 60
        while "animkit viewer:" not in line and time.time() < end:
            line = proc.stdout.readline()
        assert "animkit viewer:" in line
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    assert "could not open bad.bvh" in err and "line 4" in err
    assert not list(tmp.glob("animkit-uploads-*"))


def test_mesh_colours_from_the_material():
    """Base colour factor times the texture at each face's UV centroid (glTF: UV origin at the
    top-left, factor in linear space). Oracle: the sRGB transfer function written out here."""
    from types import SimpleNamespace

    from animkit.viewer.framework import BODY_RGB, mesh_colour_groups

    def to_lin(c):
        c = c / 255.0
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)

    def to_srgb(c):
        return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055) * 255

    tex = np.zeros((2, 2, 4), np.uint8)
    tex[0, 0, :3], tex[0, 1, :3] = (200, 30, 30), (30, 200, 30)  # top row
    tex[1, 0, :3], tex[1, 1, :3] = (30, 30, 200), (250, 250, 250)
    tex[..., 3] = 255
    factor = np.array([1.0, 0.5, 1.0, 1.0])
    # one triangle per texel, its UVs inside that texel; texel (row, col) has UV centre
    # ((col + 0.5) / 2, (row + 0.5) / 2)
    uvs, faces = [], []
    for f, (row, col) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1), (1, 1)]):
        c = np.array([(col + 0.5) / 2, (row + 0.5) / 2])
        uvs += list(c + np.array([[-0.1, -0.1], [0.1, -0.1], [0.0, 0.1]]))
        faces.append([3 * f, 3 * f + 1, 3 * f + 2])
    mesh = SimpleNamespace(
        faces=np.array(faces),
        uvs=np.array(uvs),
        material=SimpleNamespace(base_color=factor, texture=tex),
    )
    groups = mesh_colour_groups(mesh)
    got = {tuple(sel.tolist()): rgb for rgb, sel in groups}
    texel = {0: (0, 0), 1: (0, 1), 2: (1, 0), 3: (1, 1)}
    want = {}
    for f, (r, c) in texel.items():
        rgb = tuple(
            int(x) for x in np.round(to_srgb(to_lin(tex[r, c, :3].astype(float)) * factor[:3]))
        )
        want[(f, 4) if f == 3 else (f,)] = rgb
    assert set(got) == set(want)
    for k in want:
        assert np.abs(np.array(got[k]) - want[k]).max() <= 1
    plain = SimpleNamespace(
        faces=np.array(faces),
        uvs=None,
        material=SimpleNamespace(base_color=[0.8] * 3 + [1], texture=None),
    )
    assert mesh_colour_groups(plain)[0][0] == (231, 231, 231)
    none = SimpleNamespace(faces=np.array(faces), uvs=None, material=None)
    assert mesh_colour_groups(none)[0][0] == BODY_RGB


def test_timeline_shows_a_gltf_clips_key_times(make_viewer, shared_data):
    """Key ticks where the file's keys are (oracle: the glTF clip's own key times)."""
    import re

    from animkit import load

    fox = shared_data / "gltf/khronos_via_bevy/Fox.glb"
    v = make_viewer([str(fox)])
    v.tick(0.1)
    clip = load(str(fox)).motions[0]
    keys = np.asarray(clip.key_times) - clip.start_time
    svg = v.strip.content
    xs = np.array([float(x) for x in re.findall(r"class='key' x1='([\d.]+)'", svg)])
    label_w, w = 70, 280 - 70 - 4
    assert xs == pytest.approx(label_w + w * keys / keys.max(), abs=0.06)


def test_apps_use_only_the_public_framework_api():
    from pathlib import Path

    import animkit.viewer.apps as apps

    for path in Path(apps.__file__).parent.glob("*.py"):
        text = path.read_text()
        assert "viewer._" not in text and "._owned" not in text, path.name


def test_library_takes_path_objects(shared_data):
    # regression: Library and start() called .startswith on their arguments
    from pathlib import Path

    from animkit.viewer.library import Library

    f = Path(shared_data) / "bvh/bvh-toolbox/walk01.bvh"
    lib = Library([f], folder=Path(shared_data) / "bvh/bandai_namco")
    assert "walk01.bvh" in lib.choices()
    assert lib.open("walk01.bvh").motion.num_frames == 101


def test_no_joint_sphere_for_a_static_ground_joint(make_viewer, shared_data):
    # regression (fresh-clone trial): Bandai's joint_Root stayed on the floor as a yellow dot
    f = shared_data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh"
    v = make_viewer([str(f)])
    v.tick(0.1)
    view = v.app.players[0].view if hasattr(v.app, "players") else None
    if view is None:
        pytest.skip("the playback app keeps no players list")
    sk = view.entry.skeleton
    pts = np.asarray(view.joints_h.points)
    assert len(pts) == len(sk) - 1
    root = view.positions[sk.index("joint_Root")]
    assert np.min(np.linalg.norm(pts - root, axis=-1)) > 0.05  # nothing drawn at joint_Root


def test_floor_stays_under_a_walk_carried_on_by_root_motion(make_viewer):
    # regression (fresh-clone trial): the built-in walk with root motion left the fixed 60 m
    # floor within half a minute, and the character floated over white space
    v = make_viewer(["builtin:walk"])
    v.open_file("builtin:walk")
    v.set_root_motion(True)
    for _ in range(90 * 10):  # 90 s of playback in 0.1 s frames
        v.tick(0.1)
    pts = np.asarray(v.app.framing_points())
    centre = np.median(pts, axis=0)
    assert abs(centre[2]) > 60  # it has walked far beyond the floor's first extent
    floor = np.asarray(v.scene._handle_from_node_name["/floor"].position)
    assert np.max(np.abs((centre - floor)[[0, 2]])) < 30  # still standing on the floor


def test_camera_frames_only_what_is_drawn_of_a_static_ground_joint_skeleton(
    make_viewer, shared_data
):
    # regression (CI): with Bandai's joint_Root no longer drawn, the framing points still held
    # it (on the floor at the origin, 5 m from the running body), so the settled camera was
    # centred beside the character
    f = shared_data / "bvh/bandai_namco/dataset-2_run_normal_001.bvh"
    v = make_viewer([str(f)])
    v.tick(0.1)
    view = v.app.players[0].view
    sk = view.entry.skeleton
    root = view.positions[sk.index("joint_Root")]
    pts = np.asarray(v.app.framing_points())
    assert np.min(np.linalg.norm(pts - root, axis=-1)) > 0.5  # joint_Root is 5 m away
    drawn = np.asarray(view.joints_h.points)
    lo, hi = drawn.min(axis=0), drawn.max(axis=0)
    span = float((hi - lo).max())
    inside = np.all((pts >= lo - span) & (pts <= hi + span), axis=1)
    assert inside.all()  # every framed point is near the drawn body
