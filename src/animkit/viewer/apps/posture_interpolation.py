"""Posture interpolation: two postures of a walk left and right, the interpolated one between
them in a colour blended between theirs; and a several-posture averaging mode (the weighted
Karcher mean of :func:`animkit.interpolation.blend`)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...interpolation import blend, interpolate
from ...motion import Motion, Posture
from ..framework import App, CharacterView
from . import _interp_common as common

ORDER = 40
SIDE = 1.2  # display metres: the two postures at x = -SIDE and +SIDE
AVERAGED = 4  # postures in the averaging mode
MODES = ("Two postures", "Average of several (Karcher)")


def pose_set(motion: Motion, times: list[float], forward: NDArray) -> list[Posture]:
    """The postures of ``motion`` at ``times`` (s from its start), each in its own ground
    frame (body above the origin, facing +Z)."""
    return [common.to_ground(motion.posture_at(motion.start_time + t), forward) for t in times]


def two_postures(
    motion: Motion, ta: float, tb: float, forward: NDArray
) -> tuple[Posture, Posture, Posture]:
    """A and B each in its own ground frame, and B in A's ground frame (where it stands
    relative to A in the walk): what the middle figure interpolates between."""
    pa = motion.posture_at(motion.start_time + ta)
    pb = motion.posture_at(motion.start_time + tb)
    frame = common.ground_of(pa, forward)
    return (
        common.to_ground(pa, forward),
        common.to_ground(pb, forward),
        common.to_ground(pb, forward, frame),
    )


def pinned(posture: Posture, forward: NDArray) -> Posture:
    """The posture with its body's horizontal position at the origin (heading kept)."""
    g, _ = common.ground_of(posture, forward)
    return common.moved(posture, 0.0, -g)


class PostureInterpolationApp(App):
    name = "Posture interpolation"
    help = (
        "Two postures of a walk, **A** (orange, left) and **B** (blue, right); between them "
        "`interpolate(A, B, w)`: every joint slerped on the shortest arc, the root position "
        "linearly, its colour blending from A's to B's. Set **w** with the slider or drag the "
        "handle above the middle figure sideways; **D** pins the root's horizontal position. "
        "*Average of several* shows four postures behind and their weighted Karcher mean "
        "(`blend`) in front."
    )
    keys: ClassVar[dict[str, str]] = {"D": "Pin the root's horizontal position"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.weight = 0.5
        self.pin = False
        self.mode = MODES[0]
        self.weights = [1.0] * AVERAGED
        self.times: tuple[float, float] | None = None
        self._entries: dict = {}  # (source id, role) -> Entry: mesh nodes made once per role

    # ------------------------------------------------------------------ source
    def _source(self):
        loaded = [e for e in self.viewer.entries if e.motion.num_frames >= 10]
        walks = [e for e in loaded if "walk" in e.name.lower()] or loaded
        if walks:
            base = walks[0]
            return base, common.head(base.motion, 900)
        base, motions = common.builtin_sources(self.viewer)
        return base, motions["walk"]

    def _entry(self, role: str) -> object:
        key = (id(self.base), id(self.motion), role)
        e = self._entries.get(key)
        if e is None:
            e = common.derived(self.base, self.motion, role)
            self._entries[key] = e
        return e

    def _view(self, role: str, offset, colour) -> CharacterView:
        v = self.own(
            CharacterView(
                self.viewer,
                f"/app/pi_{role}",
                self._entry(role),
                offset=offset,
                colour=colour,
                skeleton=self.viewer.show_skeleton,
                mesh=self.viewer.show_mesh,
                recentre=False,
            )
        )
        v.set_colour(colour)
        return v

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        gui = self.viewer.gui
        self.base, self.motion = self._source()
        self.forward = common.facing_forward(self.motion)
        d = float(self.motion.duration)
        if self.times is None or max(self.times) > d:
            # about half a step apart, as the course's 3.00 s and 3.74 s of its walk
            ta = min(3.0, 0.2 * d)
            self.times = (ta, min(ta + 0.25 * d, ta + 0.74, d))
        self.mode_dd = self.own(gui.add_dropdown("Mode", MODES, initial_value=self.mode))
        self.w_slider = self.own(gui.add_slider("Weight w", 0.0, 1.0, 0.01, self.weight))
        self.pin_cb = self.own(gui.add_checkbox("Pin root (D)", self.pin))
        step = max(float(self.motion.frame_time), 1e-3)
        self.ta_slider = self.own(gui.add_slider("Posture A at (s)", 0.0, d, step, self.times[0]))
        self.tb_slider = self.own(gui.add_slider("Posture B at (s)", 0.0, d, step, self.times[1]))
        self.avg_sliders = [
            self.own(gui.add_slider(f"Weight {i + 1}", 0.0, 1.0, 0.01, self.weights[i]))
            for i in range(AVERAGED)
        ]
        self.info = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.mode_dd.on_update(lambda _e: later(self._set_mode, delay=0.0))
        self.w_slider.on_update(lambda _e: later(self._set_weight, delay=0.0))
        self.pin_cb.on_update(lambda _e: later(self._set_pin, delay=0.0))
        for s in (self.ta_slider, self.tb_slider, *self.avg_sliders):
            s.on_update(lambda _e: later(self._set_inputs, delay=0.0))
        self.views: dict[str, CharacterView] = {}
        self.gizmo = None
        self._build()

    def _build(self) -> None:
        """(Re)make the figures of the current mode."""
        for v in list(self.views.values()):
            self.drop(v)
        if self.gizmo is not None:
            self.drop(self.gizmo)
            self.gizmo = None
        self.views = {}
        two = self.mode == MODES[0]
        for s in (self.w_slider, self.pin_cb, self.ta_slider, self.tb_slider):
            s.visible = two
        for s in self.avg_sliders:
            s.visible = not two
        if two:
            self.views["a"] = self._view("a", (-SIDE, 0.0, 0.0), common.ORANGE)
            self.views["b"] = self._view("b", (SIDE, 0.0, 0.0), common.BLUE)
            self.views["mid"] = self._view("mid", (0.0, 0.0, 0.0), common.ORANGE)
            self.gizmo = self.own(
                self.viewer.add_gizmo("/app/pi_handle", self._dragged, scale=0.3, rotate=False)
            )
        else:
            n = AVERAGED
            for i in range(n):
                x = (i - (n - 1) / 2) * 1.1
                self.views[f"p{i}"] = self._view(
                    f"p{i}", (x, 0.0, -1.4), common.PALETTE[i % len(common.PALETTE)]
                )
            self.views["mean"] = self._view("mean", (0.0, 0.0, 0.6), common.ORANGE)
        self.update()

    # ------------------------------------------------------------------ controls
    def _set_mode(self) -> None:
        if self.mode_dd.value != self.mode:
            self.mode = self.mode_dd.value
            self._build()
            self.viewer.frame_camera(reset=True)  # the figures moved: frame them again

    def set_weight(self, w: float) -> None:
        """The interpolation weight, clamped to [0, 1]."""
        self.weight = float(np.clip(w, 0.0, 1.0))
        if abs(self.w_slider.value - self.weight) > 1e-9:
            self.w_slider.value = self.weight
        self.update()

    def _set_weight(self) -> None:
        self.set_weight(float(self.w_slider.value))

    def _set_pin(self) -> None:
        self.pin = bool(self.pin_cb.value)
        self.update()

    def _set_inputs(self) -> None:
        self.times = (float(self.ta_slider.value), float(self.tb_slider.value))
        self.weights = [float(s.value) for s in self.avg_sliders]
        self.update()

    def _dragged(self, position, _wxyz, phase: str) -> None:
        """The handle: its sideways position sets the weight (x = -SIDE..SIDE -> 0..1)."""
        self.set_weight((float(position[0]) + SIDE) / (2 * SIDE))
        if phase == "end":
            self._place_handle()

    def _place_handle(self) -> None:
        if self.gizmo is not None and "mid" in self.views:
            top = self.views["mid"].positions[:, 1].max()
            self.gizmo.set_pose(((2 * self.weight - 1) * SIDE, top + 0.35, 0.0))

    def on_key(self, key: str) -> None:
        if key == "D":
            self.pin = not self.pin
            self.pin_cb.value = self.pin
            self.update()

    def reset(self) -> None:
        self.set_weight(0.5)

    def display_changed(self) -> None:
        for v in self.views.values():
            v.set_visible(self.viewer.show_skeleton, self.viewer.show_mesh)
            v.set_colour(v.colour)
        self.update()

    def entries_changed(self, added, removed) -> None:
        self.stop()
        self.start()

    # ------------------------------------------------------------------ drawing
    def blended(self) -> dict[str, Posture]:
        """The postures drawn now, by figure (ground frames, file units)."""
        if self.mode == MODES[0]:
            ta, tb = self.times
            a, b, b_in_a = two_postures(self.motion, ta, tb, self.forward)
            mid = interpolate(a, b_in_a, self.weight)
            if self.pin:
                mid = pinned(mid, self.forward)
            return {"a": a, "b": b, "mid": mid}
        d = float(self.motion.duration)
        times = [d * (i + 0.5) / AVERAGED for i in range(AVERAGED)]
        poses = pose_set(self.motion, times, self.forward)
        w = np.asarray(self.weights, dtype=float)
        if not np.any(w > 0):
            w = np.ones(AVERAGED)
        out = {f"p{i}": p for i, p in enumerate(poses)}
        out["mean"] = pinned(blend(poses, w), self.forward)
        return out

    def update(self) -> None:
        poses = self.blended()
        for role, p in poses.items():
            self.views[role].update(p)
        if self.mode == MODES[0]:
            self.views["mid"].set_colour(
                common.mix([common.ORANGE, common.BLUE], [1 - self.weight, self.weight])
            )
            self._place_handle()
            ta, tb = self.times
            self.info.content = (
                f"A at {ta:.2f} s, B at {tb:.2f} s of *{self.motion.name or self.base.name}*; "
                f"w = {self.weight:.2f}{' (root pinned)' if self.pin else ''}"
            )
        else:
            w = np.asarray(self.weights, dtype=float)
            w = w / w.sum() if w.sum() > 0 else np.full(AVERAGED, 1 / AVERAGED)
            cols = [common.PALETTE[i % len(common.PALETTE)] for i in range(AVERAGED)]
            self.views["mean"].set_colour(common.mix(cols, w))
            self.info.content = "Weights " + ", ".join(f"{x:.2f}" for x in w)

    # ------------------------------------------------------------------ framework output
    def seek(self, t: float) -> None:
        self.update()

    def step(self, dt: float) -> None:
        pass  # still postures: nothing plays

    def framing_points(self) -> NDArray | None:
        if not self.views:
            return None
        return np.concatenate([v.points for v in self.views.values()])

    def pickable(self) -> list[CharacterView]:
        return list(self.views.values())


APP = PostureInterpolationApp
