"""Motion transition (the course's): three walks played one after another by an
:class:`animkit.transition.Sequencer`; number keys queue a clip, a click or the up arrow queues
the next one in cycle, and **D** switches between transition (crossfade over the clips' blend
intervals), plain connection and inertialization. With nothing queued the current clip repeats.

The clips come from the loaded files (three walks on one skeleton), else from the walks of the
viewer's folder (``--dir``), else from the built-in data (walk, run and a slow walk retimed from
the walk). The timeline strip shows the previous clip, the transition and the next clip, each
clip's blend intervals as bands, on a window from two seconds before now to three after.
"""

from __future__ import annotations

import itertools
import os
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import AnimkitError
from ...motion import Motion
from ..framework import App, CharacterView, Click, Track
from . import _interp_common as common

ORDER = 75
MODES = ("transition", "connection", "inertialization")
MODE_LABELS = {
    "transition": "Transition (crossfade)",
    "connection": "Connection (no blend)",
    "inertialization": "Inertialization",
}
BEFORE, AFTER = 2.0, 3.0  # seconds of the timeline window before and after now
CHUNK = 1 / 30  # seconds: seek steps the stream in pieces no longer than this
MAX_SEEK = 120.0  # seconds: a seek steps the stream at most this far
#: the clips' colours: orange (the viewer's character), blue, brick red, then more
CLIP_RGB = (common.ORANGE, common.BLUE, (200, 72, 58), common.PURPLE, (214, 180, 60), common.GREEN)
CLIP_COLOUR_NAMES = ("orange", "blue", "red", "purple", "yellow", "green")
BAND_CSS = "#2b2b2b"  # the blend intervals' bands on the timeline (dark over any clip colour)
LEGEND = (
    "*Timeline*: bar colour = the clip's character colour; dark bands = its blend-in and "
    "blend-out intervals (on the *transition* row: where one clip blends into the next); "
    "red line = now. *Time* slider: the current clip (stream seconds)."
)


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


def slow_walk(walk: Motion, factor: float = 1.35) -> Motion:
    """The walk retimed ``factor`` times slower (:func:`animkit.deformation.time_warp`),
    named ``slow walk``."""
    from ...deformation import time_warp

    n = max(round(walk.duration * factor / walk.frame_time) + 1, 2)
    src = walk.start_time + np.linspace(0.0, float(walk.duration), n)
    m = time_warp(walk, src)
    return Motion(
        walk.skeleton,
        m.rotations,
        m.root_positions,
        walk.frame_time,
        translations=m.translations,
        scales=m.scales,
        name="slow walk",
    )


def make_clip(motion: Motion):
    """The course's walk clip (:meth:`animkit.transition.Clip.from_gait`: begin, blend-in end,
    blend-out start and end on the heel strikes of two gait cycles); a clip with fewer strikes
    (the built-in walk holds two cycles and four strikes) takes begin, blend-in end and
    blend-out start on its first three strikes and ends two half-cycles on (at most at its
    end); no strikes: the whole motion with the Clip's default blend intervals."""
    from ...blending import gait_key_times
    from ...transition import Clip

    try:
        return Clip.from_gait(motion)
    except AnimkitError:
        pass
    try:
        k = np.asarray(gait_key_times([motion])[0], dtype=float)
    except AnimkitError:
        k = np.zeros(0)
    end = float(motion.start_time + motion.duration)
    if k.size >= 3:
        stop = min(float(k[0] + 2 * (k[2] - k[0])), end)
        if stop > k[2]:
            return Clip(motion, begin=k[0], blend_in=k[1], blend_out=k[2], end=stop, key_times=k)
    return Clip(motion)


def equivalent_group(pairs, count: int, most: int | None = None) -> list:
    """The first ``(entry, motion)`` pairs, in order, whose skeletons are equivalent (the same
    joints, hierarchy and offsets: what a Sequencer needs), when at least ``count`` of them
    are; at most ``most`` (default ``count``); else ``[]``."""
    groups: list[list] = []
    for e, m in pairs:
        for g in groups:
            if g[0][1].skeleton.is_equivalent(m.skeleton):
                g.append((e, m))
                break
        else:
            groups.append([(e, m)])
        for g in groups:
            if len(g) >= (most or count):
                return g[: most or count]
    for g in groups:
        if len(g) >= count:
            return g[: most or count]
    return []


class MotionTransitionApp(App):
    """State (kept across app switches): :attr:`mode` (one of :data:`MODES`), :attr:`seq`
    (the :class:`animkit.transition.Sequencer`), :attr:`names` and :attr:`clips`."""

    name = "Motion transition"
    help = (
        "Clips played one after another by a `Sequencer`: keys **1**-**9** queue a clip, a "
        "**click** in the scene or **Up** queues the next one in cycle; with nothing queued "
        "the current clip repeats. **D** switches *transition* (the previous clip's blend-out "
        "interval crossfaded into the next clip's blend-in interval, aligned on the ground), "
        "*connection* (the next clip starts where the previous ended) and *inertialization* "
        "(switch at once, the offset decays). The colour blends during a transition; the "
        "timeline shows the previous clip, the transition and the next clip (blend intervals "
        "as bands) from 2 s before now to 3 s after. The camera follows."
    )
    keys: ClassVar[dict[str, str]] = {"arrowup": "Queue the next clip", "D": "Transition mode"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.mode = MODES[0]
        self.seq = None
        self.view: CharacterView | None = None
        self._sources_key: tuple | None = None
        self._folder_cache: dict[str, object] = {}
        self.names: list[str] = []
        self.clips: list = []

    # ------------------------------------------------------------------ sources

    def _folder_walks(self) -> list[tuple[object, Motion]]:
        """Three straight walks of the viewer's folder (``--dir``) on one skeleton, loaded
        once (sorted by name; turns, side steps and backward walks left out)."""
        lib = self.viewer.library
        if not lib.folder:
            return []
        names = [
            k
            for k, p in lib.allowed.items()
            if not p.startswith("builtin:")
            and os.path.dirname(p) == lib.folder
            and "walk" in k.lower()
            and not any(w in k.lower() for w in ("turn", "back", "left", "right"))
        ]
        found = []
        for key in sorted(names):
            entry = self._folder_cache.get(key)
            if entry is None:
                try:
                    entry = lib.open(key)
                except AnimkitError:
                    continue
                self._folder_cache[key] = entry
            found.append((entry, entry.motion))
            group = equivalent_group(found, 3)
            if group:
                return group
        return []

    def sources(self) -> tuple[object, list[Motion], list[str]]:
        """(entry whose character draws them, motions, labels): three to nine loaded walks
        on one skeleton, else three walks of the folder, else the built-in walk, run and a
        slow walk."""
        loaded = [
            (e, m)
            for e in self.viewer.entries
            for m in e.motions
            if m.num_frames >= 10 and common.travels(e, m)
        ]
        group = equivalent_group(loaded, 3, most=9) or self._folder_walks()
        if group:
            base = group[0][0]
            labels = common.short_names([e.name for e, _ in group])
            return base, [common.head(m, 1200) for _, m in group], labels
        base, motions = common.builtin_sources(self.viewer)
        walk = motions["walk"]
        return base, [walk, motions["run"], slow_walk(walk)], ["walk", "run", "slow walk"]

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        gui = self.viewer.gui
        base, motions, names = self.sources()
        # the same clips (the built-in ones are made afresh each time): the stream goes on
        key = (id(base), tuple(names), tuple(m.num_frames for m in motions))
        if key != self._sources_key or self.seq is None:
            self._sources_key = key
            self.base = base
            self.names = list(names)
            self.clips = [make_clip(m) for m in motions]
            self._restart()
        self.colours = [CLIP_RGB[i % len(CLIP_RGB)] for i in range(len(self.clips))]
        self.keys = {
            **{str(i + 1): f"Queue clip {i + 1}" for i in range(min(len(self.clips), 9))},
            **type(self).keys,
        }
        self.mode_dd = self.own(
            gui.add_dropdown(
                "Mode (D)", [MODE_LABELS[m] for m in MODES], initial_value=MODE_LABELS[self.mode]
            )
        )
        self.clip_buttons = self.own(
            gui.add_button_group(
                "Queue", [f"{i + 1} {n}"[:14] for i, n in enumerate(self.names[:9])]
            )
        )
        self.next_btn = self.own(gui.add_button("Next in cycle (Up)"))
        self.info = self.own(gui.add_markdown(""))
        later = self.viewer.later
        labels = {v: k for k, v in MODE_LABELS.items()}
        self.mode_dd.on_update(
            lambda _e: later(self.set_mode, labels[self.mode_dd.value], delay=0.0)
        )
        self.clip_buttons.on_click(
            lambda e: later(self.queue, int(e.target.value.split()[0]) - 1, delay=0.0)
        )
        self.next_btn.on_click(lambda _e: later(self.queue_next, delay=0.0))
        entry = common.derived(self.base, self.clips[0].motion, "transition")
        self.view = self.own(
            CharacterView(
                self.viewer,
                "/app/transition",
                entry,
                colour=self.colour(),
                skeleton=self.viewer.show_skeleton,
                mesh=self.viewer.show_mesh,
                bone_colour=self.colour(),
            )
        )
        self.posture = self.seq.posture()
        self.update()

    # ------------------------------------------------------------------ control

    def indices(self) -> tuple[int | None, int, int | None]:
        """(previous, current, pending) clip indices (None: no previous clip / nothing
        queued: the current one repeats)."""
        seq = self.seq
        prev = seq.timeline()[0][0] if seq.previous is not None else None
        q = seq.queued
        return prev, int(seq.current_index), (int(q[0]) if q else None)

    def _restart(self) -> None:
        """A new stream from the first clip; the journal of what was asked starts afresh."""
        from ...transition import Sequencer

        self.seq = Sequencer(self.clips, mode=self.mode)
        #: what was asked, in stream time: (time, "queue", clip index) or (time, "mode", mode)
        self.journal: list[tuple[float, str, object]] = []
        self._done = 0  # how many journal events the stream has passed
        self.first_mode = self.mode

    def _record(self, what: str, arg) -> None:
        """A new request now: it replaces what the journal held after now (scrubbing back
        and asking anew branches the stream)."""
        del self.journal[self._done :]
        self.journal.append((self.time(), what, arg))
        self._done = len(self.journal)
        self._apply(what, arg)

    def _apply(self, what: str, arg) -> None:
        if what == "queue":
            self.seq.queue(int(arg))
        else:
            self.seq.mode = self.mode = str(arg)

    def queue(self, i: int) -> None:
        """Queue clip ``i`` (0-based) to play next."""
        if isinstance(i, bool) or not 0 <= int(i) < len(self.clips):
            raise AnimkitError(f"clip: expected 0..{len(self.clips) - 1}, got {i!r}")
        self._record("queue", int(i))
        self.update()

    def queue_next(self) -> None:
        """Queue the next clip in cycle (after the last queued one, else the current one)."""
        q = self.seq.queued
        last = int(q[-1]) if q else int(self.seq.current_index)
        self.queue((last + 1) % len(self.clips))  # what Sequencer.next() queues

    def set_mode(self, mode: str) -> None:
        """Transition, connection or inertialization (:data:`MODES`) from the next switch on."""
        if mode not in MODES:
            raise AnimkitError(f"mode: expected one of {MODES}, got {mode!r}")
        if mode != self.mode:
            self._record("mode", mode)
        self._sync_mode()
        self.update()

    def _sync_mode(self) -> None:
        if self.mode_dd.value != MODE_LABELS[self.mode]:
            self.mode_dd.value = MODE_LABELS[self.mode]

    def on_key(self, key: str) -> None:
        if key == "D":
            self.set_mode(MODES[(MODES.index(self.mode) + 1) % len(MODES)])
        elif key == "arrowup":
            self.queue_next()
        elif key.isdigit():
            self.queue(int(key) - 1)

    def on_click(self, click: Click) -> None:
        self.queue_next()

    def reset(self) -> None:
        """Key R: the stream starts again from the first clip (the mode is kept)."""
        self._restart()
        self.posture = self.seq.posture()
        self.update()

    # ------------------------------------------------------------------ time

    def _play_to(self, t: float, chunk: float | None = CHUNK) -> None:
        """Advance the stream to time ``t``, applying the journal's requests at their times
        (steps of at most ``chunk`` seconds; None: one step between requests)."""
        while True:
            at = t
            due = self._done < len(self.journal) and self.journal[self._done][0] <= t + 1e-9
            if due:
                at = self.journal[self._done][0]
            left = at - self.time()
            while left > 1e-12:
                d = left if chunk is None else min(chunk, left)
                self.seq.step(d)
                left = at - self.time()
            if not due:
                return
            _, what, arg = self.journal[self._done]
            self._done += 1
            self._apply(what, arg)

    def step(self, dt: float) -> None:
        self._play_to(self.time() + float(dt), chunk=None)
        self.posture = self.seq.posture()
        self.update()

    def seek(self, t: float) -> None:
        """Go to stream time ``t``. The stream plays forward only: a later time is reached by
        stepping (at most :data:`MAX_SEEK` seconds on), an earlier one by playing the stream
        again from its start with what was queued (and the modes chosen) at the times it was,
        like a recording; asking for a clip after scrubbing back replaces what came later."""
        from ...transition import Sequencer

        t = max(float(t), 0.0)
        if t < self.time() - 1e-9:
            self.mode = self.first_mode
            self.seq = Sequencer(self.clips, mode=self.mode)
            self._done = 0
        self._play_to(min(t, self.time() + MAX_SEEK))
        self._sync_mode()
        self.posture = self.seq.posture()
        self.update()

    def time(self) -> float:
        return float(self.seq.time) if self.seq is not None else 0.0

    def clock(self) -> tuple[float, float, float]:
        """Stream time, the end of the clips placed so far (the current one and the next),
        and the current clip's frame time: the slider scrubs the stream played so far."""
        ft = float(self.seq.current.motion.frame_time)
        end = max(float(x[2]) for x in self.seq.timeline())
        return self.time(), max(end, self.time()), ft

    def current_span(self) -> tuple[float, float]:
        """(start, end) of the clip playing now, stream seconds."""
        t = self.time()
        items = sorted(self.timeline_items(), key=lambda x: x[1])
        now = [x for x in items if x[1] <= t + 1e-9] or items[:1]
        return float(now[-1][1]), float(now[-1][2])

    def slider(self) -> tuple[float, float, str]:
        """The Time slider spans the current clip (stream seconds; scrubbing back replays)."""
        a, b = self.current_span()  # to 0.01 s outwards (the slider's end labels)
        lo, hi = np.floor(a * 100) / 100, np.ceil(max(b, self.time()) * 100) / 100
        return float(lo), float(hi), "Clip time (s)"

    def finished(self) -> bool:
        return False

    # ------------------------------------------------------------------ drawing

    def colour(self) -> tuple[int, int, int]:
        """The drawn colour: the current clip's, blended from the previous clip's by the
        transition weight while in transition."""
        prev, cur, _ = self.indices()
        if self.seq.state == "transition" and prev is not None:
            w = float(self.seq.weight)
            return common.mix([self.colours[prev], self.colours[cur]], [1.0 - w, w])
        return tuple(self.colours[cur])

    def update(self) -> None:
        if self.view is None:
            return
        rgb = self.colour()
        if tuple(self.view.colour) != rgb:
            self.view.set_colour(rgb)
            self.view.set_bone_colour(rgb)  # a loaded file has no mesh to carry it
        self.view.update(self.posture)
        seq = self.seq
        _, cur, _ = self.indices()
        lines = [
            f"**{MODE_LABELS[self.mode]}**, state **{seq.state}**"
            + (f" (weight {float(seq.weight):.2f})" if seq.state == "transition" else ""),
            f"Playing **{self.clip_label(cur)}**",
            "Queue: "
            + (
                " → ".join(f"**{self.clip_label(int(i))}**" for i in seq.queued)
                if seq.queued
                else "empty (the current clip repeats)"
            ),
            LEGEND,
        ]
        self.info.content = "  \n".join(lines)

    def clip_label(self, i: int | None) -> str:
        """A clip's name with its character colour, e.g. ``slow walk (red)``."""
        if i is None:
            return "-"
        return f"{self.names[i]} ({CLIP_COLOUR_NAMES[i % len(CLIP_COLOUR_NAMES)]})"

    def display_changed(self) -> None:
        self.view.set_visible(self.viewer.show_skeleton, self.viewer.show_mesh)
        self.view.set_colour(self.colour())
        self.view.set_bone_colour(self.colour())
        self.view.update(self.posture)

    def entries_changed(self, added, removed) -> None:
        self.stop()
        self.start()

    def timeline_window(self) -> tuple[float, float, float]:
        t = self.time()
        return t - BEFORE, t + AFTER, t

    def timeline_items(self) -> list[tuple[int, float, float, float, float]]:
        """The sequencer's timeline: ``(clip index, start, end, blend-in end, blend-out
        start)`` in stream seconds."""
        return [tuple(x) for x in self.seq.timeline()]

    def tracks(self) -> list[Track]:
        """Previous, transition and next: the clip before the current one, the overlaps where
        one clip blends into the next, and the current clip (then the queued one), each clip
        with its blend-in and blend-out intervals as bands."""
        t = self.time()
        items = sorted(self.timeline_items(), key=lambda x: x[1])
        k = max((i for i, x in enumerate(items) if x[1] <= t + 1e-9), default=0)

        def row(label: str, item) -> Track:
            i, a, b, bi, bo = item
            return Track(
                label,
                float(b - a),
                float(t - a) if a <= t <= b else None,
                spans=((0.0, float(bi - a)), (float(bo - a), float(b - a))),
                offset=float(a),
                colour=_hex(self.colours[int(i)]),  # the character's colour
                span_colour=BAND_CSS,
            )

        rows = []
        rows.append(row("previous", items[k - 1]) if k > 0 else Track("previous", 0.0))
        overlaps = [
            (float(nxt[1]), float(prev[2]))
            for prev, nxt in itertools.pairwise(items)
            if nxt[1] < prev[2]
        ]
        end = max(float(x[2]) for x in items) if items else t + AFTER
        rows.append(Track("transition", end, None, spans=overlaps, span_colour=BAND_CSS))
        if items:
            rows.append(row("next", items[k]))
            if k + 1 < len(items):
                rows.append(row("queued", items[k + 1]))
        return rows

    def framing_points(self) -> NDArray | None:
        return None if self.view is None else self.view.points

    def pickable(self) -> list[CharacterView]:
        return [] if self.view is None else [self.view]


APP = MotionTransitionApp
