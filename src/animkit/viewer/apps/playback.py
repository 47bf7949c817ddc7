"""Motion playback: every loaded file side by side, each looping by its own clip's rule."""

from __future__ import annotations

from ..framework import App, Player

ORDER = 10
SPACING = 1.3  # display metres between the characters' slots


class PlaybackApp(App):
    name = "Motion playback"
    help = (
        "Plays every loaded motion (BVH, ASF/AMC, glTF) side by side; each clip loops at its "
        "own duration. With *Root motion* (on for a single file) a walk carries on forward at "
        "each loop and the camera follows. Use the timeline to pause "
        "(**S**), step (**N**/**P**), switch speed 1.0 / 0.1 (**W**) or scrub. Pick a clip for "
        "files with several animations below. Add files in *Files*; **M** switches app."
    )

    def start(self) -> None:
        self.clip_menus: dict[int, object] = {}
        self.empty = None
        for entry in self.viewer.entries:
            self._add(entry)
        self._layout()

    def _add(self, entry) -> Player:
        player = self.add_player(
            entry,
            f"/app/play{entry.uid}",
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
        )
        if len(entry.motions) > 1:
            names = [m.name or f"clip {k}" for k, m in enumerate(entry.motions)]
            dd = self.own(
                self.viewer.gui.add_dropdown(
                    f"{entry.name[:24]} clip", names, initial_value=names[entry.current]
                )
            )
            dd.on_update(
                lambda _e, p=player, dd=dd, names=names: self.viewer.later(
                    self._pick, p, names.index(dd.value), delay=0.0
                )
            )
            self.clip_menus[entry.uid] = dd
        return player

    def _layout(self) -> None:
        n = len(self.players)
        for i, p in enumerate(self.players):
            p.view.set_slot(((i - (n - 1) / 2) * SPACING, 0.0, 0.0))
            p.view.update(p.posture)
        if n == 0 and self.empty is None:
            self.empty = self.own(
                self.viewer.gui.add_markdown("*Nothing loaded: add a file in Files.*")
            )
        elif n and self.empty is not None:
            self.drop(self.empty)
            self.empty = None

    def _pick(self, player: Player, k: int) -> None:
        player.entry.current = k
        player.set_clip(player.entry.motion)

    def entries_changed(self, added, removed) -> None:
        """Only the changed characters are added or removed; the others keep playing."""
        t = self.time()
        for entry in removed:
            for p in [p for p in self.players if p.entry is entry]:
                self.remove_player(p)
            dd = self.clip_menus.pop(entry.uid, None)
            if dd is not None:
                self.drop(dd)
        for entry in added:
            self._add(entry).seek(t)
        self._layout()


APP = PlaybackApp
