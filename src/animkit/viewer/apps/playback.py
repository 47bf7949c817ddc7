"""Motion playback: every loaded file side by side, looping on the shared timeline."""

from __future__ import annotations

import numpy as np

from ..framework import App, CharacterView

ORDER = 10


class PlaybackApp(App):
    name = "Motion playback"
    help = (
        "Plays every loaded motion (BVH, ASF/AMC, glTF) side by side. Use the timeline to pause "
        "(**S**), step (**N**/**P**), switch speed 1.0 / 0.1 (**W**) or scrub. Pick a clip for "
        "files with several animations below. Add files in *Files*; **M** switches app."
    )

    def activate(self) -> None:
        gui = self.server.gui
        self.views: list[CharacterView] = []
        entries = self.viewer.shown_entries()
        spacing = 1.3
        for i, entry in enumerate(entries):
            x = (i - (len(entries) - 1) / 2) * spacing
            view = CharacterView(
                self.viewer,
                f"/app/play{i}",
                entry,
                offset=(x, 0.0, 0.0),
                skeleton=self.viewer.show_skeleton,
                mesh=self.viewer.show_mesh,
            )
            self.views.append(view)
            self.handles.append(_Remover(view))
            if len(entry.motions) > 1:
                dd = gui.add_dropdown(
                    f"{entry.name[:24]} clip",
                    [m.name or f"clip {k}" for k, m in enumerate(entry.motions)],
                    initial_value=entry.motion.name or f"clip {entry.current}",
                )
                dd.on_update(lambda _e, entry=entry, dd=dd: self._pick(entry, dd))
                self.handles.append(dd)
        if not entries:
            self.handles.append(gui.add_markdown("*Nothing loaded: add a file in Files.*"))

    def _pick(self, entry, dd) -> None:
        names = [m.name or f"clip {k}" for k, m in enumerate(entry.motions)]
        entry.current = names.index(dd.value)
        self.viewer._sync_duration()

    def update(self, t: float) -> None:
        for view in self.views:
            view.update(
                view.entry.motion.posture_at(
                    t, mode="loop" if self.viewer.timeline.loop else "clamp"
                )
            )

    def focus(self):
        if not self.views:
            return None
        pts = [
            v.entry.motion.posture_at(self.viewer.timeline.time).root_position * v.scale + v.offset
            for v in self.views
        ]
        return np.mean(pts, axis=0)


class _Remover:
    """Adapts a CharacterView to the handles list (removed on deactivate)."""

    def __init__(self, view: CharacterView) -> None:
        self.view = view

    def remove(self) -> None:
        self.view.remove()


APP = PlaybackApp
