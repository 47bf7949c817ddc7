"""Motion interpolation: two walks (or a walk and a run) blended with a weight after time
alignment (:func:`animkit.blending.blend_motions`), played cycle after cycle with root motion
while the camera follows; alignment can be turned off to see the feet slide."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...action import Action
from ...blending import blend_motions
from ...contacts import foot_sliding
from ...motion import Motion, Posture
from ...rotations import quat_apply
from ...trajectory import yaw_quaternions
from ..framework import App, CharacterView, Track
from . import _interp_common as common

ORDER = 50
BESIDE = 0.9  # display metres: the inputs walk this far left and right of the blend


def blended_key_times(keys: list[NDArray], w: float) -> NDArray:
    """The blend's key times (from 0): each key interval lasts the weighted mean of the
    inputs' intervals."""
    seg = (1.0 - w) * np.diff(keys[0]) + w * np.diff(keys[1])
    return np.concatenate([[0.0], np.cumsum(seg)])


class MotionInterpolationApp(App):
    name = "Motion interpolation"
    help = (
        "Two motions blended with weight **w** (`blend_motions`): with *time alignment* each "
        "motion's time is mapped piecewise-linearly between its key times (heel strikes) so "
        "the steps match; the ground frames are aligned so the blend (orange) walks on cycle "
        "after cycle (root motion) and the camera follows. The inputs walk beside it (blue: "
        "w = 0, green: w = 1) at the times the blend maps to. Turn the alignment off to see "
        "the feet slide (the foot sliding is measured below)."
    )
    keys: ClassVar[dict[str, str]] = {"A": "Time alignment on / off"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.weight = 0.5
        self.aligned = True
        self.show_inputs = True
        self._cache: dict = {}

    def _sources(self):
        pair = common.same_skeleton_group(self.viewer.entries, 2, keep=common.travels)
        if pair:
            (ea, ma), (eb, mb) = pair
            return ea, common.head(ma, 1200), common.head(mb, 1200), ea.name, eb.name
        base, motions = common.builtin_sources(self.viewer)
        return base, motions["walk"], motions["run"], "walk", "run"

    def _entry(self, role: str, motion: Motion):
        key = (id(self.base), id(self.inputs[0]), id(self.inputs[1]), role)
        return common.cached_entry(self._cache, key, self.base, motion, role)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        gui = self.viewer.gui
        self.base, a, b, *names = self._sources()
        self.names = tuple(names)
        self.inputs = (a, b)
        self.forward = common.facing_forward(a)
        self.keys_in, self.keys_how = common.cycle_key_times([a, b])
        self.w_slider = self.own(gui.add_slider("Weight w", 0.0, 1.0, 0.01, self.weight))
        self.align_cb = self.own(gui.add_checkbox("Time alignment (A)", self.aligned))
        self.inputs_cb = self.own(gui.add_checkbox("Show the inputs", self.show_inputs))
        self.info = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.w_slider.on_update(lambda _e: later(self._set_weight, delay=0.0))
        self.align_cb.on_update(lambda _e: later(self._set_align, delay=0.0))
        self.inputs_cb.on_update(lambda _e: later(self._set_inputs, delay=0.0))
        self.sliding_in = [foot_sliding(m) for m in self.inputs]
        motion, self.sliding = self._blend()
        self.player = self.add_player(
            self._entry("blend", motion),
            "/app/mi_blend",
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
            root_motion=True,
        )
        self.input_views = [
            self.own(
                CharacterView(
                    self.viewer,
                    f"/app/mi_in{i}",
                    self._entry(f"in{i}", m),
                    colour=c,
                    skeleton=self.viewer.show_skeleton,
                    mesh=self.viewer.show_mesh,
                    recentre=False,
                )
            )
            for i, (m, c) in enumerate(zip(self.inputs, (common.BLUE, common.GREEN), strict=True))
        ]
        for v in self.input_views:
            v.set_colour(v.colour)
        self._use(motion, keep_place=False)

    def _blend(self) -> tuple[Motion, float]:
        """The blend at the current weight and alignment, and its foot sliding (units/s)."""
        w = self.weight
        key = (id(self.inputs[0]), id(self.inputs[1]), "blend", round(w, 4), self.aligned)
        got = self._cache.get(key)
        if got is None:
            if self.aligned:
                m = blend_motions(list(self.inputs), [1 - w, w], key_times=self.keys_in)
            else:
                m = blend_motions(list(self.inputs), [1 - w, w], align="none")
            got = self._cache[key] = (m, foot_sliding(m))
        return got

    def _reblend(self) -> None:
        motion, self.sliding = self._blend()
        self._use(motion)

    def _use(self, motion: Motion, keep_place: bool = True) -> None:
        """Play ``motion`` from the same phase of the cycle, continuing from where the
        character stands (its ground frame kept) so a weight change does not jump."""
        p = self.player
        phase = 0.0
        if keep_place:
            phase = p.local_time() / max(float(p.action.clip.duration), 1e-9)
            g_old, a_old = common.ground_of(p.posture, self.forward)
        p.edit = None
        p.view.entry.motions = [motion]
        p.action = Action(motion, loop=self.viewer.loop, root_motion=p.root_motion)
        raw = p.action.seek(phase * float(motion.duration))
        if keep_place:
            g_new, a_new = common.ground_of(raw, self.forward)
            yaw = a_old - a_new
            shift = g_old - quat_apply(yaw_quaternions(yaw), g_new)
            p.edit = lambda q, yaw=yaw, shift=shift: common.moved(q, yaw, shift)
        p.seek(phase * float(motion.duration))
        self.update()
        sl = self.sliding
        s = self.base.display_scale * 100
        how = f"time alignment by {self.keys_how}" if self.aligned else "no time alignment"
        self.info.content = (
            f"*{self.names[0]}* and *{self.names[1]}*, w = {self.weight:.2f}, {how}.  \n"
            f"Foot sliding: blend **{sl * s:.1f} cm/s** (inputs {self.sliding_in[0] * s:.1f} "
            f"and {self.sliding_in[1] * s:.1f} cm/s)"
        )

    # ------------------------------------------------------------------ controls
    def set_weight(self, w: float) -> None:
        """The blend weight of the second motion, clamped to [0, 1]."""
        self.weight = float(np.clip(w, 0.0, 1.0))
        if abs(self.w_slider.value - self.weight) > 1e-9:
            self.w_slider.value = self.weight
        self._reblend()

    def _set_weight(self) -> None:
        if abs(float(self.w_slider.value) - self.weight) > 1e-9:
            self.set_weight(float(self.w_slider.value))

    def set_aligned(self, on: bool) -> None:
        self.aligned = bool(on)
        if self.align_cb.value != self.aligned:
            self.align_cb.value = self.aligned
        self._reblend()

    def _set_align(self) -> None:
        if bool(self.align_cb.value) != self.aligned:
            self.set_aligned(bool(self.align_cb.value))

    def _set_inputs(self) -> None:
        self.show_inputs = bool(self.inputs_cb.value)
        self.display_changed()

    def on_key(self, key: str) -> None:
        if key == "A":
            self.set_aligned(not self.aligned)

    def display_changed(self) -> None:
        sk, me = self.viewer.show_skeleton, self.viewer.show_mesh
        self.player.view.set_visible(sk, me)
        for v in self.input_views:
            v.set_visible(sk and self.show_inputs, me and self.show_inputs)
            v.set_colour(v.colour)
        self.player.view.update(self.player.posture)
        self.update()

    def entries_changed(self, added, removed) -> None:
        self.stop()
        self.start()

    def reset(self) -> None:
        self.player.edit = None
        self.seek(0.0)

    # ------------------------------------------------------------------ drawing
    def input_postures(self) -> list[Posture]:
        """The inputs at the times the blend's current time maps to, each standing beside
        the blend (in its ground frame, ``BESIDE`` metres to its left and right)."""
        t = self.player.local_time()
        if self.aligned:
            kb = blended_key_times(self.keys_in, self.weight)
            times = [float(np.interp(t, kb, k)) for k in self.keys_in]
        else:
            times = [t, t]
        frame = common.ground_of(self.player.posture, self.forward)
        g, a = frame
        q = yaw_quaternions(a)
        out = []
        for m, tm, side in zip(self.inputs, times, (-1.0, 1.0), strict=True):
            local = common.to_ground(m.posture_at(m.start_time + tm), self.forward)
            lateral = np.array([side * BESIDE / self.base.display_scale, 0.0, 0.0])
            out.append(common.moved(local, a, g + quat_apply(q, lateral)))
        return out

    def update(self) -> None:
        if self.show_inputs and hasattr(self, "input_views"):
            for v, p in zip(self.input_views, self.input_postures(), strict=True):
                v.update(p)

    def tracks(self) -> list[Track]:
        d = float(self.player.action.clip.duration)
        keys = blended_key_times(self.keys_in, self.weight) if self.aligned else []
        rows = [Track(f"blend w={self.weight:.2f}", d, self.player.local_time(), keys=keys)]
        for name, m, k in zip(self.names, self.inputs, self.keys_in, strict=True):
            rows.append(Track(name, float(m.duration), None, keys=[float(x) for x in k]))
        return rows

    def framing_points(self) -> NDArray | None:
        pts = [self.player.view.points]
        if self.show_inputs:
            pts += [v.points for v in self.input_views]
        return np.concatenate(pts)

    def pickable(self) -> list[CharacterView]:
        return [self.player.view, *self.input_views]


APP = MotionInterpolationApp
