"""The viewer's server side: apps, timeline, file safety (no browser)."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from animkit import AnimkitError
from animkit.viewer import start
from animkit.viewer.framework import Timeline
from animkit.viewer.library import MAX_UPLOAD_BYTES, Library


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_timeline():
    tl = Timeline(duration=2.0, frame_time=0.1)
    tl.advance(0.05)
    assert tl.time == pytest.approx(0.05)
    tl.advance(5.0)  # a slow frame is capped
    assert tl.time == pytest.approx(0.05 + 1 / 15)
    tl.playing = False
    tl.step(3)
    assert tl.frame == 4
    tl.loop = False
    tl.playing = True
    tl.time = 1.99
    tl.advance(0.05)
    assert tl.time == 2.0 and not tl.playing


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


def test_apps_run_and_switch(shared_data):
    v = start(
        [
            str(shared_data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"),
            str(shared_data / "gltf/khronos_via_bevy/Fox.glb"),
        ],
        port=free_port(),
        test_mode=True,
    )
    try:
        assert len(v.library.entries) == 2
        for k in range(len(v.app_types)):
            v.switch_app(k)
            v.timeline.time = 0.5
            v._update_now()
        v.later(v.open_file, "nope.bvh", delay=0.0)
        v._run_pending()
        assert "Could not open" in v.status.content
        assert v.app is not None
        # the skinned glTF shows in the skinning app
        v.switch_app("Skinning")
        assert any(e.name == "Fox.glb" for e, *_ in v.app.items)
    finally:
        v.stop()


def test_builtin_default_scene():
    v = start(port=free_port(), test_mode=True)
    try:
        assert [e.name for e in v.library.entries] == ["builtin:walk"]
        assert v.library.entries[0].character is not None  # the skinned body
        assert "builtin:character" in v.library.choices()
        view = v.app.views[0]
        frames = view.update(v.library.entries[0].motion.posture(0))
        assert np.all(np.isfinite(frames.positions))
    finally:
        v.stop()
