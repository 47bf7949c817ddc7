"""Keyframe playback: a keyframe motion whose keys were taken from a mocap walk
(:func:`animkit.interpolation.reduce_keyframes`), playing beside the mocap it came from, its key
postures laid out to the side, the interpolation between keys selectable, the keys marked on
the timeline."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...action import Action
from ...interpolation import reduce_keyframes
from ...kinematics import joint_positions_arrays
from ...motion import KeyframeMotion, Motion
from ..framework import App, CharacterView, Track
from . import _interp_common as common

ORDER = 45
CURVES = ("step", "linear", "hermite", "squad")
SHOW = ("keyframes, mocap and keys", "keyframes only", "mocap only")
MOCAP_SIDE = 1.0  # display metres: the mocap 1 m to the side of the keyframe motion
KEYS_X = -1.2  # the key postures' row, along z
KEYS_SHOWN = 8  # at most this many key postures drawn


def keyframes(motion: Motion, tolerance: float, interpolation: str) -> KeyframeMotion:
    """Keys from ``motion`` (chosen by :func:`reduce_keyframes` with squad curves, within
    ``tolerance`` file units) played with ``interpolation``."""
    km = reduce_keyframes(motion, tolerance, "squad", max_keys=64)
    if interpolation == "squad":
        return km
    t = km.key_times
    rot, root, tr, sc = km.sample_arrays(t)
    return KeyframeMotion(
        motion.skeleton,
        t,
        rot,
        root,
        translations=tr,
        scales=sc,
        name=km.name,
        interpolation=interpolation,
    )


def max_error(motion: Motion, km: KeyframeMotion) -> float:
    """The largest world joint position error (file units) of ``km`` against ``motion`` at
    ``motion``'s frame times."""
    times = motion.start_time + np.arange(motion.num_frames) * motion.frame_time
    a = joint_positions_arrays(motion.skeleton, *km.sample_arrays(times))
    b = joint_positions_arrays(
        motion.skeleton,
        motion.rotations,
        motion.root_positions,
        motion.translations,
        motion.scales,
    )
    return float(np.max(np.linalg.norm(a - b, axis=-1)))


class KeyframePlaybackApp(App):
    name = "Keyframe playback"
    help = (
        "A keyframe motion (orange) made from the keys that `reduce_keyframes` takes from a "
        "mocap walk, played beside that mocap (blue, 1 m to the side); the key postures stand "
        "in a row on the left (purple) and are ticks on the timeline. Pick how the keys are "
        "interpolated: *step* holds them, *linear* slerps, *hermite* and *squad* are smooth "
        "C1 curves. A larger tolerance takes fewer keys. **D** cycles what is shown."
    )
    keys: ClassVar[dict[str, str]] = {"D": "Cycle what is shown"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.interpolation = "squad"
        self.tolerance_pct = 3.0  # % of the body height
        self.show = 0
        self._cache: dict = {}  # (source ids, role) -> Entry / keyframe motion

    def _source(self):
        loaded = [e for e in self.viewer.entries if e.motion.num_frames >= 10]
        walks = [e for e in loaded if "walk" in e.name.lower()] or loaded
        if walks:
            base = walks[0]
            return base, common.head(base.motion, 480)
        base, motions = common.builtin_sources(self.viewer)
        return base, motions["walk"]

    def _entry(self, role: str, motion: Motion):
        key = (id(self.base), id(self.mocap), role)
        return common.cached_entry(self._cache, key, self.base, motion, role)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        gui = self.viewer.gui
        self.base, self.mocap = self._source()
        self.forward = common.facing_forward(self.mocap)
        self.curve_dd = self.own(
            gui.add_dropdown("Interpolation", CURVES, initial_value=self.interpolation)
        )
        self.tol_slider = self.own(
            gui.add_slider("Tolerance (% height)", 0.5, 10.0, 0.5, self.tolerance_pct)
        )
        self.show_dd = self.own(gui.add_dropdown("Show (D)", SHOW, initial_value=SHOW[self.show]))
        self.info = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.curve_dd.on_update(lambda _e: later(self._set_curve, delay=0.0))
        self.tol_slider.on_update(lambda _e: later(self._set_tolerance, delay=0.0))
        self.show_dd.on_update(lambda _e: later(self._set_show, delay=0.0))
        self.key_views: list[CharacterView] = []
        self.km = self._keyframes()
        view = dict(skeleton=self.viewer.show_skeleton, mesh=self.viewer.show_mesh)
        self.kf_player = self.add_player(
            self._entry("keyframes", self.km.to_motion(30.0)),
            "/app/kf_keys",
            offset=(0.0, 0.0, 0.0),
            root_motion=False,
            **view,
        )
        self.mocap_player = self.add_player(
            self._entry("mocap", self.mocap),
            "/app/kf_mocap",
            offset=(MOCAP_SIDE, 0.0, 0.0),
            colour=common.BLUE,
            root_motion=False,
            **view,
        )
        self.mocap_player.view.set_colour(common.BLUE)
        self._use_keyframes()
        self._apply_show()

    def _keyframes(self) -> KeyframeMotion:
        tol = self.tolerance_pct / 100.0 * self.base.height
        key = (id(self.base), id(self.mocap), "km", self.interpolation, tol)
        km = self._cache.get(key)
        if km is None:
            km = keyframes(self.mocap, tol, self.interpolation)
            self._cache[key] = km
        return km

    def _use_keyframes(self) -> None:
        """Play the current keyframe motion and lay out its key postures."""
        t = self.time()
        p = self.kf_player
        p.view.entry.motions = [self.km.to_motion(30.0)]
        p.action = Action(self.km, loop=self.viewer.loop, root_motion=p.root_motion)
        for v in self.key_views:
            self.drop(v)
        self.key_views = []
        times = self.km.key_times
        pick = np.unique(np.linspace(0, len(times) - 1, min(KEYS_SHOWN, len(times))).round())
        n = len(pick)
        for slot, k in enumerate(pick.astype(int)):
            posture = common.to_ground(self.km.posture_at(float(times[k])), self.forward)
            entry = self._entry(f"key{slot}", common.still(posture, f"key {k}"))
            v = self.own(
                CharacterView(
                    self.viewer,
                    f"/app/kf_pose{slot}",
                    entry,
                    offset=(KEYS_X, 0.0, (slot - (n - 1) / 2) * 0.9),
                    colour=common.PURPLE,
                    skeleton=self.viewer.show_skeleton,
                    mesh=self.viewer.show_mesh,
                    recentre=False,
                )
            )
            v.set_colour(common.PURPLE)
            v.update(posture)
            self.key_views.append(v)
        err = max_error(self.mocap, self.km) * self.base.display_scale
        shown = f" ({n} shown)" if n < len(times) else ""
        rate = len(times) / max(float(self.mocap.duration), 1e-9)
        self.info.content = (
            f"**{len(times)} keys**{shown} from {self.mocap.num_frames} frames of "
            f"*{self.mocap.name or self.base.name}* ({rate:.1f} keys/s); *{self.interpolation}*: "
            f"largest joint error {err * 100:.1f} cm"
        )
        self.seek(t)

    # ------------------------------------------------------------------ controls
    def _set_curve(self) -> None:
        if self.curve_dd.value != self.interpolation:
            self.interpolation = self.curve_dd.value
            self.km = self._keyframes()
            self._use_keyframes()

    def _set_tolerance(self) -> None:
        v = float(self.tol_slider.value)
        if v != self.tolerance_pct:
            self.tolerance_pct = v
            self.km = self._keyframes()
            self._use_keyframes()
            self._apply_show()

    def _set_show(self) -> None:
        self.show = SHOW.index(self.show_dd.value)
        self._apply_show()

    def on_key(self, key: str) -> None:
        if key == "D":
            self.show = (self.show + 1) % len(SHOW)
            self.show_dd.value = SHOW[self.show]
            self._apply_show()

    def _apply_show(self) -> None:
        self.kf_player.view.node.visible = self.show in (0, 1)
        self.mocap_player.view.node.visible = self.show in (0, 2)
        for p, on in (
            (self.kf_player, self.show in (0, 1)),
            (self.mocap_player, self.show in (0, 2)),
        ):
            p.view.set_visible(self.viewer.show_skeleton and on, self.viewer.show_mesh and on)
            p.view.update(p.posture)
        for v in self.key_views:
            v.set_visible(
                self.viewer.show_skeleton and self.show == 0,
                self.viewer.show_mesh and self.show == 0,
            )

    def display_changed(self) -> None:
        self._apply_show()

    def entries_changed(self, added, removed) -> None:
        t = self.time()
        self.stop()
        self.start()
        self.seek(t)

    # ------------------------------------------------------------------ output
    def _shown_players(self):
        return [
            p
            for p, on in (
                (self.kf_player, self.show in (0, 1)),
                (self.mocap_player, self.show in (0, 2)),
            )
            if on
        ]

    def tracks(self) -> list[Track]:
        t0 = self.km.start_time
        return [
            Track(
                f"keys ({self.interpolation})",
                float(self.km.duration),
                self.kf_player.local_time(),
                keys=[float(k - t0) for k in self.km.key_times],
            ),
            Track("mocap", float(self.mocap.duration), self.mocap_player.local_time()),
        ]

    def framing_points(self) -> NDArray | None:
        pts = [p.view.points for p in self._shown_players()]
        if self.show == 0:
            pts += [v.points for v in self.key_views]
        return np.concatenate(pts) if pts else None

    def pickable(self) -> list[CharacterView]:
        return [p.view for p in self.players] + self.key_views


APP = KeyframePlaybackApp
