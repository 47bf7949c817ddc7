"""Motion deformation (the course's): a punch warped towards an edited key posture at a key
time (:func:`animkit.deformation.warp`), blended in and out over set durations; the deformed
motion beside (or over) the original; the key posture edited by dragging an effector with IK;
saved as BVH.

The course's example is the default: the built-in punch, key at 0.80 s, blend-in 0.70 s,
blend-out 0.50 s, the key posture made by moving the right hand 0.2 m down with IK. **Space**
toggles playing and key-pose editing; the timeline's *Time* slider scrubs, the *Key window*
slider's three thumbs set (key - blend-in, key, key + blend-out); **D** cycles what is shown.

Colours: the deformed motion is drawn in the viewer's character colour (orange, where the
course draws it green: every app draws its main character in that colour) and the original as a
white see-through ghost (its bones show through it).
"""

from __future__ import annotations

import os
import re
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...action import Action
from ...errors import AnimkitError
from ...ik import solve
from ...kinematics import forward_kinematics
from ...motion import Motion, Posture
from ..framework import BODY_RGB, App, CharacterView, Click, Player, Track
from . import _interp_common as common
from .inverse_kinematics import limb_ends

ORDER = 80
KEY_TIME, BLEND_IN, BLEND_OUT = 0.80, 0.70, 0.50  # the course's punch (seconds)
HAND_DROP = 0.2  # display metres: the course's key posture moves the right hand down this much
SHOW = ("both", "deformed", "original")
LAYOUTS = ("side by side", "overlaid")
BESIDE = 0.55  # display metres: each character's distance from the middle, side by side
ORIGINAL_RGB = (236, 236, 232)  # white
GHOST = 0.4  # the original's skin opacity
EFFECTOR_RGB = (40, 200, 70)


PUNCH = "punch (built-in)"
MAX_FRAMES = 3000  # frames of a loaded motion deformed (edits stay interactive)


def source_motion(viewer, choice: str | None = None) -> tuple[object, Motion, str]:
    """(entry that draws it, the motion to deform, a short name for files): the loaded file
    labelled ``choice``, else the built-in punch on the built-in character (the course's)."""
    from ...data import load_default

    for e in viewer.entries:
        if choice is not None and e.name == choice:
            stem = os.path.splitext(e.name.split(":")[-1])[0]
            return e, common.head(e.motion, MAX_FRAMES), re.sub(r"[^\w.-]", "_", stem)
    data = load_default()
    name = "punch" if "punch" in data.motions else "wave"
    return viewer.builtin_character(), data.motion(name, 30.0), name


def right_hand(names) -> int:
    """The right hand's joint index (by name: ``right_hand``, ``RightHand``, ``Hand_R``, ...;
    else a left hand, else the last joint)."""
    from ...skeleton import side_of

    ends = limb_ends(names)
    for part in ("right hand", "left hand"):
        if part in ends:
            return list(names).index(ends[part])
    for want in ("r", "l"):  # suffix side markers (Bandai's Hand_R)
        for i, n in enumerate(names):
            low = n.lower()
            if ("hand" in low or "wrist" in low) and "finger" not in low and side_of(n) == want:
                return i
    return len(names) - 1


class MotionDeformationApp(App):
    """State (kept across app switches): :attr:`key_time`, :attr:`blend_in`,
    :attr:`blend_out` (seconds), :attr:`key_posture` (file units), :attr:`effector` (joint
    index), :attr:`editing`, :attr:`show` (:data:`SHOW`) and :attr:`layout` (:data:`LAYOUTS`);
    :attr:`deformed` is the warped motion and :attr:`saved` the last BVH written."""

    name = "Motion deformation"
    help = (
        "A punch (or a loaded *Motion*) deformed by motion warping (`warp`): every frame "
        "within the window "
        "[key - blend-in, key + blend-out] is moved towards the **key posture** by a smooth "
        "weight (slerped rotation offsets, root offset). **Space** toggles playing and editing "
        "the key posture: drag the gizmo on the effector (IK; click a joint to choose it). The "
        "*Key window* slider sets blend-in start, key time and blend-out end; *Time* scrubs. "
        "**D** cycles deformed (orange), original (white) or both; *Save BVH* writes the "
        "deformed motion into the viewer's output folder (never the input folder) and "
        "offers it as a download."
    )
    keys: ClassVar[dict[str, str]] = {"space": "Play / edit the key posture", "D": "Display"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.key_time, self.blend_in, self.blend_out = KEY_TIME, BLEND_IN, BLEND_OUT
        self.key_posture: Posture | None = None
        self.effector: int | None = None
        self.editing = False
        self.show = SHOW[0]
        self.layout = LAYOUTS[0]
        self.saved: str | None = None
        self.message = ""
        self.gizmo = None
        self.source_choice: str | None = None  # a loaded file's label; None: the punch
        self._source_key: tuple | None = None

    # ------------------------------------------------------------------ setup

    def start(self) -> None:
        gui = self.viewer.gui
        self.base, self.motion, self.source_name = source_motion(self.viewer, self.source_choice)
        m = self.motion
        self.duration = float(m.duration)
        self.scale = self.base.display_scale
        sk = m.skeleton
        key = (id(self.base), self.source_name)
        if key != self._source_key:  # another motion: the course's defaults, fitted to it
            self._source_key = key
            self.key_posture = self.effector = None
            self._course = True
            k = KEY_TIME if self.duration >= KEY_TIME + BLEND_OUT else 0.5 * self.duration
            self.key_time = k
            self.blend_in = min(BLEND_IN, k)
            self.blend_out = min(BLEND_OUT, self.duration - k)
        if self.effector is None:
            self.effector = right_hand(sk.names)
        if self.key_posture is None:
            self.key_posture = self.course_key_posture()
        sources = [PUNCH, *(e.name for e in self.viewer.entries)]
        here = self.source_choice if self.source_choice in sources else PUNCH
        self.source_dd = self.own(gui.add_dropdown("Motion", sources, initial_value=here))
        self.show_dd = self.own(gui.add_dropdown("Show (D)", SHOW, initial_value=self.show))
        self.layout_dd = self.own(gui.add_dropdown("Layout", LAYOUTS, initial_value=self.layout))
        self.mode_btn = self.own(gui.add_button("Edit the key posture (Space)"))
        lo, k, hi = self.window()
        self.window_slider = self.own(
            gui.add_multi_slider(
                "Key window (s)",
                0.0,
                round(self.duration, 2),
                0.01,
                (round(lo, 2), round(k, 2), round(hi, 2)),
                min_range=0.02,
                marks=((0.0, "0"), (round(self.duration, 2), f"{self.duration:.1f}")),
                hint="blend-in start, key time, blend-out end",
            )
        )
        self.effector_dd = self.own(
            gui.add_dropdown("Effector", sk.names, initial_value=sk.names[self.effector])
        )
        self.reset_btn = self.own(
            gui.add_button("Reset key posture", hint="the course's: the hand 0.2 m down")
        )
        self.save_btn = self.own(gui.add_button("Save BVH"))
        self.info = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.source_dd.on_update(lambda _e: later(self.set_source, self.source_dd.value, delay=0.0))
        self.show_dd.on_update(lambda _e: later(self.set_show, self.show_dd.value, delay=0.0))
        self.layout_dd.on_update(lambda _e: later(self.set_layout, self.layout_dd.value, delay=0.0))
        self.mode_btn.on_click(lambda _e: later(self.toggle_editing, delay=0.0))
        self.window_slider.on_update(lambda _e: later(self._window_from_gui, delay=0.0))
        self.effector_dd.on_update(
            lambda _e: later(self.set_effector, sk.names.index(self.effector_dd.value), delay=0.0)
        )
        self.reset_btn.on_click(lambda _e: later(self.reset_key_posture, delay=0.0))
        self.save_btn.on_click(lambda e: later(self.save, e.client, delay=0.0))
        self.original_entry = common.derived(self.base, m, "original")
        self.deformed = self.warped()
        self.deformed_entry = common.derived(self.base, self.deformed, "deformed")
        self.deformed_player: Player = self.add_player(
            self.deformed_entry,
            "/app/deform_deformed",
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
            root_motion=False,
        )
        self.original_player: Player = self.add_player(
            self.original_entry,
            "/app/deform_original",
            colour=ORIGINAL_RGB,
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
            opacity=GHOST,
            root_motion=False,
            bone_colour=ORIGINAL_RGB,
        )
        self.original_player.view.set_colour(ORIGINAL_RGB)
        self.deformed_player.view.set_colour(BODY_RGB)
        # the bones carry the colours too (a loaded file has no mesh to show them)
        self.deformed_player.view.set_bone_colour(BODY_RGB)
        self.eff_h = self.own(
            self.viewer.scene.add_point_cloud(
                "/app/deform_effector",
                np.zeros((1, 3), np.float32),
                EFFECTOR_RGB,
                point_size=0.07,
                point_shape="circle",
            )
        )
        self.gizmo = None
        self._place()
        if self.editing:
            self._enter_editing()
        self._clear_builtin_note()
        self.update()

    def _clear_builtin_note(self) -> None:
        """The viewer's "Loaded builtin:..." line names a file this app does not play (the
        punch): drop it (what plays is said in the app's own controls)."""
        note = getattr(self.viewer, "_last_note", "")
        if self.source_choice is None and note.startswith("Loaded **builtin:"):
            self.viewer.set_status("")

    def stop(self) -> None:
        """Remove the controls and drawings; the app's messages go with them."""
        super().stop()
        self.gizmo = None
        self.message = ""

    def set_source(self, choice: str) -> None:
        """Deform another motion: a loaded file's label, or :data:`PUNCH`."""
        want = None if choice == PUNCH else choice
        if want is not None and want not in [e.name for e in self.viewer.entries]:
            raise AnimkitError(f"motion: {choice!r} is not a loaded file")
        if want == self.source_choice:
            return
        self.source_choice = want
        self.editing = False
        self.stop()
        with self.viewer.app_folder:  # the controls go back inside the app's box
            self.start()
        self.seek(0.0)

    # ------------------------------------------------------------------ the warp

    def window(self) -> tuple[float, float, float]:
        """(blend-in start, key time, blend-out end), seconds from the motion's start."""
        return self.key_time - self.blend_in, self.key_time, self.key_time + self.blend_out

    def course_key_posture(self) -> Posture:
        """The course's key posture: the motion's posture at the key time with the effector
        (right hand) moved :data:`HAND_DROP` display metres down by IK."""
        m = self.motion
        p = m.posture_at(m.start_time + self.key_time)
        name = m.skeleton.names[self.effector]
        pos = forward_kinematics(p).positions[self.effector]
        target = pos - np.array([0.0, HAND_DROP / self.scale, 0.0])
        return solve(p, {name: target}, method="dls").posture

    def warped(self) -> Motion:
        """The motion warped to the key posture at the key time (:func:`warp`)."""
        from ...deformation import warp

        m = self.motion
        return warp(
            m,
            self.key_time,  # seconds from frame 0
            self.key_posture,
            blend_in=self.blend_in,
            blend_out=self.blend_out,
        )

    def rewarp(self) -> None:
        """Warp again (key posture or window changed) and play the result from the same
        time."""
        self.deformed = self.warped()
        p = self.deformed_player
        t = p.action.elapsed
        self.deformed_entry.motions = [self.deformed]
        p.action = Action(self.deformed, loop=p.action.loop, root_motion=False)
        p.seek(t)
        self.update()

    def set_window(self, key_time: float, blend_in: float, blend_out: float) -> None:
        """Set the key time and the blend durations (seconds; the window is clamped to the
        motion)."""
        vals = np.array([key_time, blend_in, blend_out], dtype=float)
        if not np.all(np.isfinite(vals)):
            raise AnimkitError(f"key window: expected finite seconds, got {vals.tolist()}")
        k = float(np.clip(key_time, 0.0, self.duration))
        bi = float(np.clip(blend_in, 0.0, k))
        bo = float(np.clip(blend_out, 0.0, self.duration - k))
        moved = abs(k - self.key_time) > 1e-9
        self.key_time, self.blend_in, self.blend_out = k, bi, bo
        if moved:  # a new key time: the key posture keeps its edit relative to the motion
            self.key_posture = self.course_key_posture() if self._course else self._moved_key()
        want = tuple(round(v, 2) for v in self.window())
        if tuple(round(float(v), 2) for v in self.window_slider.value) != want:
            self.window_slider.value = want
        self.rewarp()
        if self.editing:
            self._enter_editing()

    _course = True  # the key posture is still the course's (re-made at a new key time)

    def _moved_key(self) -> Posture:
        """At a new key time, the edited key posture's joint rotations over the motion's
        root there (the edit is a pose; the place follows the motion)."""
        m = self.motion
        p = m.posture_at(m.start_time + self.key_time)
        return Posture(
            p.skeleton, self.key_posture.rotations, p.root_position, p.translations, p.scales
        )

    def _window_from_gui(self) -> None:
        lo, k, hi = (float(v) for v in self.window_slider.value)
        if max(abs(a - b) for a, b in zip((lo, k, hi), self.window(), strict=True)) > 1e-6:
            self.set_window(k, k - lo, hi - k)

    def reset_key_posture(self) -> None:
        """Back to the course's key posture (the hand 0.2 m down)."""
        self._course = True
        self.key_posture = self.course_key_posture()
        self.rewarp()
        if self.editing:
            self._enter_editing()

    # ------------------------------------------------------------------ editing

    def to_display(self, p: NDArray) -> NDArray:
        v = self.deformed_player.view
        return np.asarray(p, float) * v.scale + v.offset

    def to_file(self, p: NDArray) -> NDArray:
        v = self.deformed_player.view
        return (np.asarray(p, float) - v.offset) / v.scale

    def effector_position(self) -> NDArray:
        """The effector in the key posture, display metres."""
        return self.to_display(forward_kinematics(self.key_posture).positions[self.effector])

    def toggle_editing(self) -> None:
        """Space: playing <-> editing the key posture (paused at the key time)."""
        self.editing = not self.editing
        if self.editing:
            self._enter_editing()
        else:
            if self.gizmo is not None:
                self.drop(self.gizmo)
                self.gizmo = None
            self.viewer.set_playing(True)
        self.mode_btn.label = "Play (Space)" if self.editing else "Edit the key posture (Space)"
        self.update()

    def _enter_editing(self) -> None:
        self.viewer.set_playing(False)
        for p in self.players:
            p.seek(self.key_time)
        pos = self.effector_position()
        if self.gizmo is None:
            self.gizmo = self.own(
                self.viewer.add_gizmo(
                    "/app/deform_gizmo",
                    lambda position, _q, phase: self.drag(position, phase),
                    position=tuple(pos),
                    scale=0.2,
                    rotate=False,
                )
            )
        else:
            self.gizmo.set_pose(pos)
        # no handle floating where the hidden deformed hand is
        self.gizmo.handle.visible = self.show != "original"
        self.update()

    def drag(self, position, phase: str = "update") -> None:
        """The gizmo moved to ``position`` (display metres): IK brings the effector there in
        the key posture (from the current key posture), and the motion is warped again."""
        target = self.to_file(np.asarray(position, dtype=float))
        name = self.motion.skeleton.names[self.effector]
        res = solve(self.key_posture, {name: target}, method="dls")
        self.key_posture = res.posture
        self._course = False
        self.message = f"IK error {res.error * self.scale * 1e3:.1f} mm"
        self.rewarp()
        for p in self.players:
            p.seek(self.key_time)
        self.update()

    def set_effector(self, joint: int) -> None:
        """The joint the gizmo moves."""
        self.effector = int(joint)
        names = self.motion.skeleton.names
        if self.effector_dd.value != names[self.effector]:
            self.effector_dd.value = names[self.effector]
        if self.editing:
            self._enter_editing()
        self.update()

    def on_click(self, click: Click) -> None:
        if self.editing and click.view is self.deformed_player.view and click.joint is not None:
            self.set_effector(int(click.joint))

    def on_key(self, key: str) -> None:
        if key == "space":
            self.toggle_editing()
        elif key == "D":
            self.set_show(SHOW[(SHOW.index(self.show) + 1) % len(SHOW)])

    # ------------------------------------------------------------------ display

    def set_show(self, show: str) -> None:
        if show not in SHOW:
            raise AnimkitError(f"show: expected one of {SHOW}, got {show!r}")
        self.show = show
        if self.show_dd.value != show:
            self.show_dd.value = show
        self.display_changed()

    def set_layout(self, layout: str) -> None:
        if layout not in LAYOUTS:
            raise AnimkitError(f"layout: expected one of {LAYOUTS}, got {layout!r}")
        self.layout = layout
        if self.layout_dd.value != layout:
            self.layout_dd.value = layout
        self._place()
        if self.editing:
            self._enter_editing()
        self.update()

    def _place(self) -> None:
        both = self.show == "both" and self.layout == LAYOUTS[0]
        d = BESIDE if both else 0.0
        self.deformed_player.view.set_slot((d, 0.0, 0.0))
        self.original_player.view.set_slot((-d, 0.0, 0.0))
        for p in self.players:
            p.seek(p.action.elapsed)

    def display_changed(self) -> None:
        sk, me = self.viewer.show_skeleton, self.viewer.show_mesh
        for p, role in ((self.deformed_player, "deformed"), (self.original_player, "original")):
            on = self.show in ("both", role)
            p.view.set_visible(sk and on, me and on)
            p.view.set_colour(p.view.colour)
        self._place()
        if self.editing:
            self._enter_editing()
        self.update()

    # ------------------------------------------------------------------ saving

    def save_folder(self) -> str:
        """The viewer's output folder (:meth:`Viewer.output_folder`: the ``output_dir`` it
        was given, else one temporary folder per viewer run, made on first save). Never the
        input folder (``--dir``: the user's data)."""
        return self.viewer.output_folder()

    def save(self, client=None) -> str:
        """Write the deformed motion as BVH (``<name>_deformed.bvh``, a new number when that
        exists) into :meth:`save_folder`, say the full path in the app's controls and offer
        the file to ``client`` (the browser that asked) as a download; returns the path."""
        from ...io import save

        folder = self.save_folder()
        stem = f"{self.source_name}_deformed"
        path = os.path.join(folder, f"{stem}.bvh")
        k = 2
        while os.path.exists(path):
            path = os.path.join(folder, f"{stem}_{k}.bvh")
            k += 1
        save(self.deformed, path)
        self.saved = path
        print(f"animkit view: saved {path}", flush=True)
        self.message = f"Saved `{path}`"
        if client is not None and hasattr(client, "send_file_download"):
            with open(path, "rb") as f:
                client.send_file_download(os.path.basename(path), f.read())
            self.message += " (and sent to this browser as a download)"
        self.update()
        return path

    # ------------------------------------------------------------------ time and output

    def step(self, dt: float) -> None:
        if not self.editing:
            super().step(dt)

    def seek(self, t: float) -> None:
        super().seek(t)

    def reset(self) -> None:
        """Key R: back to playing from the start (the key posture is kept)."""
        if self.editing:
            self.toggle_editing()
        self.seek(0.0)

    def update(self) -> None:
        if not hasattr(self, "info"):
            return
        self.eff_h.visible = self.editing and self.show != "original"
        if self.editing:
            self.eff_h.points = self.effector_position()[None].astype(np.float32)
        lo, k, hi = self.window()
        names = self.motion.skeleton.names
        lines = [
            f"**{'Editing the key posture' if self.editing else 'Playing'}**: "
            f"{self.source_name}, key **{k:.2f} s**, blend-in {self.blend_in:.2f} s, "
            f"blend-out {self.blend_out:.2f} s (window {lo:.2f} to {hi:.2f} s)",
            f"Effector **{names[self.effector]}** (green), shown: {self.show}, {self.layout}",
        ]
        if self.message:
            lines.append(self.message)
        self.info.content = "  \n".join(lines)

    def tracks(self) -> list[Track]:
        """Time (the original's current time) and the warp: the blend-in and blend-out
        intervals as bands, the key time as a tick."""
        t = self.deformed_player.local_time()
        lo, k, hi = self.window()
        return [
            Track("time", self.duration, t),
            Track("warp", self.duration, t, keys=(k,), spans=((lo, k), (k, hi))),
        ]

    def framing_points(self) -> NDArray | None:
        pts = [p.view.points for p, on in self._shown()]
        return np.concatenate(pts) if pts else None

    def _shown(self):
        return [
            (p, True)
            for p, role in ((self.deformed_player, "deformed"), (self.original_player, "original"))
            if self.show in ("both", role)
        ]

    def pickable(self) -> list[CharacterView]:
        return [self.deformed_player.view]


APP = MotionDeformationApp
