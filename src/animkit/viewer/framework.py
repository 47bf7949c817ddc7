"""The sample-program framework: apps, a shared timeline, camera, floor and character drawing.

The viewer runs one viser server. Its state (the loaded entries, the current app, the
timeline) is shared by every browser tab. A background loop advances the time (steps capped so
a slow frame does not jump), lets the current app update the scene, and refreshes the readout.

Adding an app is one module in :mod:`animkit.viewer.apps` that defines a subclass of
:class:`App` and names it ``APP``.
"""

from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..kinematics import SegmentFrames, end_site_positions, forward_kinematics
from ..motion import Posture
from ..skinning import bone_matrices, linear_blend_skinning
from .library import Entry, Library

__all__ = ["BODY_RGB", "App", "CharacterView", "Timeline", "Viewer"]

BODY_RGB = (226, 132, 86)  # the character's colour (tests look for it in the canvas)
BONE_RGB = (40, 105, 200)
JOINT_RGB = (240, 210, 60)
SPEEDS = ("1.0", "0.1", "free")


@dataclass
class Timeline:
    """Time in seconds, play state, speed and loop mode, shared by all apps."""

    time: float = 0.0
    playing: bool = True
    speed: float = 1.0
    loop: bool = True
    duration: float = 0.0
    frame_time: float = 1 / 30

    def advance(self, dt: float) -> None:
        if not self.playing:
            return
        self.time += min(dt, 1 / 15) * self.speed  # a slow frame does not jump
        self.wrap()

    def wrap(self) -> None:
        if self.duration <= 0:
            self.time = 0.0
        elif self.loop:
            self.time = self.time % (self.duration + self.frame_time)
        elif self.time > self.duration:
            self.time = self.duration
            self.playing = False
        self.time = max(self.time, 0.0)

    def step(self, frames: int) -> None:
        self.time += frames * self.frame_time
        if self.loop and self.duration > 0:
            self.time %= self.duration + self.frame_time
        self.time = min(max(self.time, 0.0), max(self.duration, 0.0))

    @property
    def frame(self) -> int:
        return round(self.time / self.frame_time)

    @property
    def frame_count(self) -> int:
        return round(self.duration / self.frame_time) + 1


class CharacterView:
    """Draws one entry: the skeleton (bones as lines, joints as points) and its skinned meshes,
    scaled for display and moved by ``offset``.

    Meshes are skinned here (linear blend skinning, :mod:`animkit.skinning`) and sent as one
    vertex array per mesh and frame. Driving viser's GPU skinning instead costs one message per
    bone rotation and position, about 35 us each on the server: 5 ms a frame for 75 bones.
    """

    def __init__(
        self,
        viewer: Viewer,
        root: str,
        entry: Entry,
        offset=(0.0, 0.0, 0.0),
        colour=BODY_RGB,
        skeleton: bool = True,
        mesh: bool = True,
        opacity: float | None = None,
        recentre: bool = True,
    ):
        self.viewer = viewer
        self.root = root
        self.entry = entry
        self.scale = entry.display_scale
        self.offset = np.asarray(offset, dtype=float)
        if recentre:  # start at the slot: cancel where the file places the root horizontally
            start = entry.motion.root_positions[0] * self.scale
            self.offset = self.offset - np.array([start[0], 0.0, start[2]])
        scene = viewer.server.scene
        sk = entry.skeleton
        self.child_idx = np.nonzero(sk.parents >= 0)[0]
        self.parent_idx = sk.parents[self.child_idx]
        self.bones_h = self.joints_h = None
        self.meshes: list = []
        n_lines = len(self.child_idx) + sk.num_end_sites
        if skeleton:
            self.bones_h = scene.add_line_segments(
                f"{root}/bones", np.zeros((max(n_lines, 1), 2, 3)), BONE_RGB, thickness=0.012
            )
            self.joints_h = scene.add_point_cloud(
                f"{root}/joints",
                np.zeros((len(sk), 3)),
                JOINT_RGB,
                point_size=0.035,
                point_shape="circle",
            )
        char = entry.character
        if mesh and char is not None:
            for k, sm in enumerate(char.meshes):
                h = viewer.mesh_node(entry, k, colour)
                h.opacity = opacity
                h.visible = True
                self.meshes.append((h, sm))

    def set_visible(self, skeleton: bool, mesh: bool) -> None:
        for h in (self.bones_h, self.joints_h):
            if h is not None:
                h.visible = skeleton
        for h, _ in self.meshes:
            h.visible = mesh

    def update(self, posture: Posture) -> SegmentFrames:
        """Pose the drawing; returns the segment frames (file units)."""
        frames = forward_kinematics(posture)
        s, o = self.scale, self.offset
        pos = frames.positions * s + o
        if self.bones_h is not None:
            sk = posture.skeleton
            segs = np.stack([pos[self.parent_idx], pos[self.child_idx]], axis=1)
            if sk.num_end_sites:
                es = end_site_positions(sk, frames) * s + o
                segs = np.concatenate([segs, np.stack([pos[sk.end_site_parents], es], axis=1)])
            if len(segs):
                self.bones_h.points = segs.astype(np.float32)
            self.joints_h.points = pos.astype(np.float32)
        if self.meshes:
            world = np.concatenate([frames.rotations, frames.positions[..., None]], axis=-1)
            for h, sm in self.meshes:
                bones = bone_matrices(world, sm)[None]
                v = linear_blend_skinning(bones, sm.bone_indices, sm.bone_weights, sm.mesh.vertices)
                h.vertices = (v[0] * s + o).astype(np.float32)
        return frames

    def remove(self) -> None:
        for h in (self.bones_h, self.joints_h):
            if h is not None:
                h.remove()
        for h, _ in self.meshes:
            h.visible = False  # pooled and reused (see Viewer.mesh_node)
        self.meshes = []


class App:
    """A sample app: its name, help text, controls and per-frame update.

    Subclasses set ``name`` and ``help`` and override :meth:`activate` (build controls and
    scene nodes), :meth:`update` (pose things at time ``t``) and :meth:`deactivate`.
    """

    name = "app"
    help = ""

    def __init__(self, viewer: Viewer) -> None:
        self.viewer = viewer
        self.server = viewer.server
        self.handles: list = []  # GUI handles and scene nodes removed on deactivate

    def activate(self) -> None:
        pass

    def deactivate(self) -> None:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # viser warns about nodes already removed
            for h in self.handles:
                try:
                    h.remove()
                except Exception:  # already gone
                    pass
        self.handles = []

    def update(self, t: float) -> None:
        pass

    def duration(self) -> tuple[float, float]:
        """(duration in seconds, frame time) of what the app plays."""
        entries = self.viewer.shown_entries()
        if not entries:
            return 0.0, 1 / 30
        return max(e.motion.duration for e in entries), min(e.motion.frame_time for e in entries)

    def entries_changed(self) -> None:
        """Called when files are loaded or removed."""
        self.deactivate()
        self.activate()

    def reset(self) -> None:
        self.entries_changed()

    def focus(self) -> NDArray | None:
        """World point (display units) the camera follows, or None."""
        return None


class Viewer:
    """The viewer: server, GUI, timeline loop and app switching."""

    def __init__(
        self,
        library: Library,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        test_mode: bool = False,
        apps: list[type[App]] | None = None,
    ) -> None:
        import viser

        from .apps import discover

        self.library = library
        self.test_mode = test_mode
        self.server = viser.ViserServer(host=host, port=port, label="animkit", verbose=False)
        self.lock = threading.RLock()
        self.timeline = Timeline()
        self.app_types = apps or discover()
        self.app: App | None = None
        self.follow = True
        self.show_skeleton = True
        self.show_mesh = True
        self._last_focus: NDArray | None = None
        self._stop = threading.Event()
        self._pending: list = []
        self._meshes: dict = {}
        self._entry_refs: list[Entry] = []
        self._setup_scene()
        self._setup_gui()
        self.switch_app(0)
        self._thread = threading.Thread(target=self._loop, name="animkit-viewer", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ setup

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.server.get_port()}/"

    def _setup_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+y")
        if self.test_mode:
            scene.configure_environment_map(None)
            scene.configure_default_lights(True, cast_shadow=False)
        else:
            scene.configure_default_lights(True, cast_shadow=True)
        # checkered floor of 1 m tiles
        n = 10
        light, dark = [], []
        for i in range(-n, n):
            for k in range(-n, n):
                (light if (i + k) % 2 == 0 else dark).append((i, k))
        for name, tiles, rgb in (
            ("light", light, (214, 218, 224)),
            ("dark", dark, (180, 186, 194)),
        ):
            t = np.asarray(tiles, dtype=np.float32)
            v = np.stack(
                [
                    np.c_[t[:, 0], np.zeros(len(t)), t[:, 1]],
                    np.c_[t[:, 0] + 1, np.zeros(len(t)), t[:, 1]],
                    np.c_[t[:, 0] + 1, np.zeros(len(t)), t[:, 1] + 1],
                    np.c_[t[:, 0], np.zeros(len(t)), t[:, 1] + 1],
                ],
                axis=1,
            ).reshape(-1, 3)
            base = (np.arange(len(t)) * 4)[:, None]
            f = np.concatenate([base + np.array([0, 2, 1]), base + np.array([0, 3, 2])]).astype(
                np.uint32
            )
            scene.add_mesh_simple(
                f"/floor/{name}",
                v.astype(np.float32),
                f,
                color=rgb,
                receive_shadow=not self.test_mode,
                cast_shadow=False,
            )
        self.server.on_client_connect(self._on_connect)

    def _on_connect(self, client) -> None:
        """A new tab: a camera that sees the scene (the same for every tab)."""
        client.camera.up_direction = (0.0, 1.0, 0.0)
        focus = self._last_focus if self._last_focus is not None else np.array([0.0, 0.9, 0.0])
        client.camera.position = tuple(np.array([2.6, 1.6, 4.2]) + focus * [1, 0, 1])
        client.camera.look_at = tuple(np.array([0.0, 0.9, 0.0]) + focus * [1, 0, 1])

    def _setup_gui(self) -> None:
        gui = self.server.gui
        self.app_dropdown = gui.add_dropdown("App", [a.name for a in self.app_types])
        self.app_dropdown.on_update(lambda _: self.later(self.switch_app, self.app_dropdown.value))
        self.help_md = gui.add_markdown("")
        with gui.add_folder("Timeline"):
            self.readout = gui.add_markdown("t = 0.000 s | frame 0 / 0")
            buttons = gui.add_button_group("Playback", ("<< Step", "Play / Pause", "Step >>"))
            buttons.on_click(self._on_playback_button)
            self.speed_dd = gui.add_dropdown("Speed", SPEEDS, initial_value="1.0")
            self.speed_dd.on_update(lambda _: self._set_speed())
            self.free_speed = gui.add_slider("Free speed", 0.0, 3.0, 0.05, 1.0, visible=False)
            self.free_speed.on_update(lambda _: self._set_speed())
            self.loop_cb = gui.add_checkbox("Loop", True)
            self.loop_cb.on_update(lambda _: setattr(self.timeline, "loop", self.loop_cb.value))
            self.time_slider = gui.add_slider("Time (s)", 0.0, 1.0, 0.001, 0.0)
            self.time_slider.on_update(self._on_scrub)
        with gui.add_folder("Display"):
            self.skel_cb = gui.add_checkbox("Skeleton", True)
            self.mesh_cb = gui.add_checkbox("Skinned mesh", True)
            self.follow_cb = gui.add_checkbox("Camera follows", True)
            for cb in (self.skel_cb, self.mesh_cb):
                cb.on_update(lambda _: self.later(self._set_display))
            self.follow_cb.on_update(lambda _: setattr(self, "follow", self.follow_cb.value))
        with gui.add_folder("Files"):
            choices = self.library.choices()
            self.file_dd = gui.add_dropdown("File", choices or ["(none)"], disabled=not choices)
            add = gui.add_button("Add to scene", disabled=not choices)
            add.on_click(lambda _: self.later(self.open_file, self.file_dd.value))
            clear = gui.add_button("Remove all")
            clear.on_click(lambda _: self.later(self.clear_entries))
            self.upload = gui.add_upload_button("Upload a file", hint="BVH, ASF/AMC, glTF or GLB")
            self.upload.on_upload(lambda e: self.later(self._on_upload, e))
            self.status = gui.add_markdown("")
        self.app_folder = gui.add_folder("App controls")
        for label, key, fn in (
            (
                "Next app",
                "M",
                lambda: self.switch_app((self._app_index() + 1) % len(self.app_types)),
            ),
            ("Play / pause", "S", self.toggle_play),
            ("Speed 1.0 / 0.1", "W", self._toggle_slow),
            ("Step forward", "N", lambda: self.step(1)),
            ("Step back", "P", lambda: self.step(-1)),
            ("Reset the app", "R", lambda: self.app and self.app.reset()),
        ):
            try:
                cmd = gui.add_command(label, hotkey=key)
                cmd.on_trigger(lambda _e, fn=fn: self.later(fn))
            except Exception:  # command palette unavailable in this viser version
                break

    def later(self, fn, *args, delay: float = 0.25) -> None:
        """Run ``fn(*args)`` on the viewer's loop thread, ``delay`` seconds from now. GUI
        callbacks that rebuild controls or scene nodes go through here, so that they never
        interleave with a frame update and the page has finished handling the event (a
        dropdown still closing) before its controls change; viser's client can fail otherwise."""
        with self.lock:
            self._pending.append((time.perf_counter() + delay, fn, args))

    def _run_pending(self) -> None:
        now = time.perf_counter()
        due = [p for p in self._pending if p[0] <= now]
        self._pending = [p for p in self._pending if p[0] > now]
        for _, fn, args in due:
            try:
                fn(*args)
            except Exception:
                traceback.print_exc()

    def mesh_node(self, entry: Entry, k: int, colour=BODY_RGB):
        """The scene mesh that shows mesh ``k`` of an entry's character, made once and reused
        by every app (its vertices are re-sent each frame; its faces only once)."""
        key = (id(entry), k)
        h = self._meshes.get(key)
        if h is not None:
            return h
        sm = entry.character.meshes[k]
        h = self.server.scene.add_mesh_simple(
            f"/meshes/{len(self._meshes)}",
            (sm.mesh.vertices * entry.display_scale).astype(np.float32),
            sm.mesh.faces.astype(np.uint32),
            color=colour,
            cast_shadow=not self.test_mode,
            receive_shadow=False,
        )
        self._entry_refs.append(entry)  # keeps id(entry) unique while the node lives
        self._meshes[key] = h
        return h

    # ------------------------------------------------------------------ entries

    def shown_entries(self) -> list[Entry]:
        return self.library.entries

    def add_entry(self, entry: Entry) -> None:
        with self.lock:
            self.library.entries.append(entry)
            self._refresh_app()
        notes = (
            f" ({len(entry.warnings)} warning(s): {'; '.join(entry.warnings)[:300]})"
            if entry.warnings
            else ""
        )
        self.set_status(f"Loaded **{entry.name}**{notes}")

    def clear_entries(self) -> None:
        with self.lock:
            self.library.entries.clear()
            self._refresh_app()
        self.set_status("Scene cleared")

    def open_file(self, key: str) -> None:
        try:
            entry = self.library.open(key)
        except Exception as exc:  # a bad file shows an error; the server keeps serving
            self.show_error(key, exc)
            return
        self.add_entry(entry)

    def _on_upload(self, event) -> None:
        f = self.upload.value
        try:
            entry = self.library.open_upload(f.name, f.content)
        except Exception as exc:
            self.show_error(f.name, exc)
            return
        self.add_entry(entry)

    def show_error(self, what: str, exc: Exception) -> None:
        from ..errors import AnimkitError

        msg = str(exc) if isinstance(exc, AnimkitError) else f"{type(exc).__name__}: {exc}"
        self.set_status(f"**Could not open {what}:** {msg}")
        for client in self.server.get_clients().values():
            client.add_notification(
                "Could not open file", msg[:500], color="red", auto_close_seconds=10
            )

    def set_status(self, text: str) -> None:
        self.status.content = text

    # ------------------------------------------------------------------ timeline and apps

    def _app_index(self) -> int:
        return next(
            (i for i, a in enumerate(self.app_types) if self.app and isinstance(self.app, a)), 0
        )

    def switch_app(self, which: int | str) -> None:
        with self.lock:
            if isinstance(which, str):
                which = [a.name for a in self.app_types].index(which)
            if self.app is not None:
                self.app.deactivate()
            self.app = self.app_types[which](self)
            if self.app_dropdown.value != self.app.name:
                self.app_dropdown.value = self.app.name
            self.help_md.content = self.app.help
            self._last_focus = None
            with self.app_folder:
                self.app.activate()
            self._sync_duration()
            self.app.update(self.timeline.time)

    def _refresh_app(self) -> None:
        if self.app is not None:
            with self.app_folder:
                self.app.entries_changed()
            self._sync_duration()

    def _sync_duration(self) -> None:
        d, ft = self.app.duration() if self.app else (0.0, 1 / 30)
        self.timeline.duration, self.timeline.frame_time = d, ft
        self.timeline.wrap()
        self.time_slider.max = max(d, 1e-3)
        self.time_slider.step = max(ft / 4, 1e-4)

    def toggle_play(self) -> None:
        self.timeline.playing = not self.timeline.playing
        if (
            self.timeline.playing
            and not self.timeline.loop
            and self.timeline.time >= self.timeline.duration
        ):
            self.timeline.time = 0.0

    def step(self, frames: int) -> None:
        with self.lock:
            self.timeline.playing = False
            self.timeline.step(frames)
            self._update_now()

    def _on_playback_button(self, event) -> None:
        v = event.target.value
        if v.startswith("<<"):
            self.step(-1)
        elif v.endswith(">>"):
            self.step(1)
        else:
            self.toggle_play()

    def _set_speed(self) -> None:
        v = self.speed_dd.value
        self.free_speed.visible = v == "free"
        self.timeline.speed = self.free_speed.value if v == "free" else float(v)

    def _toggle_slow(self) -> None:
        self.speed_dd.value = "0.1" if self.speed_dd.value == "1.0" else "1.0"

    def _on_scrub(self, _event) -> None:
        if getattr(self, "_scrub_internal", False):
            return
        with self.lock:
            self.timeline.time = float(self.time_slider.value)
            self.timeline.playing = False
            self._update_now()

    def _set_display(self) -> None:
        self.show_skeleton = self.skel_cb.value
        self.show_mesh = self.mesh_cb.value
        with self.lock:
            if self.app is not None:
                self.app.entries_changed()
                self.app.update(self.timeline.time)

    def _update_now(self) -> None:
        if self.app is None:
            return
        try:
            self.app.update(self.timeline.time)
        except Exception:
            traceback.print_exc()
        self._follow_camera()
        self._refresh_readout()

    def _refresh_readout(self) -> None:
        tl = self.timeline
        state = "playing" if tl.playing else "paused"
        self.readout.content = (
            f"t = {tl.time:.3f} s | frame {tl.frame} / {max(tl.frame_count - 1, 0)} | "
            f"speed {tl.speed:g} | {state}"
        )
        self._scrub_internal = True
        try:
            self.time_slider.value = min(max(tl.time, 0.0), self.time_slider.max)
        finally:
            self._scrub_internal = False

    def _follow_camera(self) -> None:
        if not self.follow or self.app is None:
            self._last_focus = None
            return
        focus = self.app.focus()
        if focus is None:
            return
        if self._last_focus is not None:
            delta = focus - self._last_focus
            delta[1] = 0.0
            if np.linalg.norm(delta) > 1e-6:
                for client in self.server.get_clients().values():
                    cam = client.camera
                    look_at = np.asarray(cam.look_at) + delta
                    cam.position = (
                        np.asarray(cam.position) + delta
                    )  # position first, as viser wants
                    cam.look_at = look_at
        self._last_focus = np.array(focus, dtype=float)

    def _loop(self) -> None:
        last = time.perf_counter()
        last_readout = 0.0
        while not self._stop.is_set():
            now = time.perf_counter()
            dt = now - last
            last = now
            with self.lock:
                self._run_pending()
                if self.app is not None and self.timeline.playing:
                    self.timeline.advance(dt)
                    try:
                        self.app.update(self.timeline.time)
                    except Exception:
                        traceback.print_exc()
                    self._follow_camera()
                if now - last_readout > 0.1:
                    self._refresh_readout()
                    last_readout = now
            period = max(min(self.timeline.frame_time, 1 / 30), 1 / 60)
            time.sleep(max(period - (time.perf_counter() - now), 0.001))

    def stop(self) -> None:
        import shutil

        self._stop.set()
        self._thread.join(timeout=2)
        self.server.stop()
        shutil.rmtree(self.library.upload_dir, ignore_errors=True)
