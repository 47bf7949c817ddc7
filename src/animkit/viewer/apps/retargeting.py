"""Retargeting: a motion played on another skeleton (:func:`animkit.retarget.retarget`), the
source and the target side by side, the joint mapping shown and editable, the result and its
self-check (bone-direction error, foot sliding) updating as the mapping changes.

The source is the first loaded file; the target is another loaded file with a different
skeleton, else the built-in humanoid (for a file on another skeleton), else (the built-in walk
alone) a made-up target: the humanoid renamed Mixamo-style, with longer legs, shorter arms and
its arms resting in an A-pose.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...contacts import body_height
from ...errors import AnimkitError
from ...motion import Motion
from ...skeleton import Skeleton
from ..framework import BODY_RGB, App, Player, Track
from ..library import Entry
from . import _interp_common as common

ORDER = 85
BESIDE = 0.8  # display metres: source left, target right of the middle
MAX_FRAMES = 900  # frames of the source retargeted (interactive edits)
NONE = "(not mapped)"
SOURCE_RGB = common.BLUE
BUILTIN_WALK = "built-in walk"
BUILTIN_TARGET = "built-in humanoid"
MADE_UP = "made-up Mixamo A-pose"

#: Mixamo's names for the built-in humanoid's joints (the made-up target)
MIXAMO = {
    "pelvis": "Hips",
    "spine": "Spine",
    "chest": "Spine1",
    "neck": "Neck",
    "head": "Head",
    "left_clavicle": "LeftShoulder",
    "left_upper_arm": "LeftArm",
    "left_forearm": "LeftForeArm",
    "left_hand": "LeftHand",
    "right_clavicle": "RightShoulder",
    "right_upper_arm": "RightArm",
    "right_forearm": "RightForeArm",
    "right_hand": "RightHand",
    "left_thigh": "LeftUpLeg",
    "left_shin": "LeftLeg",
    "left_foot": "LeftFoot",
    "left_toes": "LeftToeBase",
    "right_thigh": "RightUpLeg",
    "right_shin": "RightLeg",
    "right_foot": "RightFoot",
    "right_toes": "RightToeBase",
}
LEG, ARM = 1.18, 0.85  # the made-up target's leg and arm length factors
A_POSE = np.deg2rad(40.0)  # its arms rest this far below horizontal


def made_up_target(skeleton: Skeleton) -> Skeleton:
    """The built-in humanoid renamed Mixamo-style (``mixamorig:Hips``...), legs
    :data:`LEG` times longer, arms :data:`ARM` times, forearms and hands resting
    :data:`A_POSE` below horizontal (an A-pose rest: a T-pose source must still match)."""
    names = list(skeleton.names)
    off = np.array(skeleton.offsets, dtype=float)
    for j, n in enumerate(names):
        if any(w in n for w in ("thigh", "shin", "foot", "toes")) and n != "pelvis":
            if not n.endswith("thigh"):
                off[j] *= LEG
        if any(w in n for w in ("forearm", "hand")):
            side = 1.0 if n.startswith("left") else -1.0
            x = off[j, 0]
            c, s = np.cos(A_POSE), np.sin(A_POSE)
            off[j] = np.array([x * c, -abs(x) * s, off[j, 2]]) * ARM
            off[j, 0] = side * abs(off[j, 0])
    pelvis = names.index("pelvis") if "pelvis" in names else 0
    off[pelvis] = off[pelvis] * np.array([1.0, LEG, 1.0])
    ends = []
    for name, seg, o in zip(
        skeleton.end_site_names,
        skeleton.end_site_parents,
        np.array(skeleton.end_site_offsets, dtype=float),
        strict=True,
    ):
        if "finger" in name:
            side = 1.0 if name.startswith("left") else -1.0
            c, s = np.cos(A_POSE), np.sin(A_POSE)
            o = np.array([side * abs(o[0]) * c, -abs(o[0]) * s, o[2]]) * ARM
        elif "toe" in name:
            o = o * LEG
        ends.append((f"mixamorig:{name}", int(seg), o))
    return Skeleton(
        [f"mixamorig:{MIXAMO.get(n, n)}" for n in names],
        np.array(skeleton.parents),
        off,
        end_sites=ends,
        name=MADE_UP,
    )


def rest_motion(skeleton: Skeleton, height: float = 0.0) -> Motion:
    """A one-frame motion of the skeleton's rest pose (identity rotations)."""
    j = len(skeleton)
    rot = np.zeros((1, j, 4))
    rot[..., 0] = 1.0
    root = np.array(skeleton.offsets, dtype=float)[0][None] + np.array([0.0, height, 0.0])
    return Motion(skeleton, rot, root, 1 / 30, name="rest")


class RetargetingApp(App):
    """State: :attr:`mapping` (source joint -> target joint), :attr:`result` (the retargeted
    motion) and :attr:`report` (:func:`animkit.retarget.retarget_report`)."""

    name = "Retargeting"
    help = (
        "A motion played on another skeleton (`retarget`): world-space rotations relative to "
        "each rest pose (T-pose or A-pose), the root path scaled by leg length, foot contacts "
        "kept by IK. The source (blue) walks on the left, the target on the right. The joint "
        "mapping (guessed from the names, `guess_mapping`) is listed below: pick a target "
        "joint and the source joint that drives it (or *not mapped*); the result and its "
        "self-check (bone-direction error, foot sliding) update."
    )
    keys: ClassVar[dict[str, str]] = {"G": "Guess the mapping again"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.mapping: dict[str, str] | None = None
        self._pair_key: tuple | None = None
        self.report = None
        self.message = ""
        self.source_choice: str | None = None  # None: the default pair (see pair)
        self.target_choice: str | None = None

    # ------------------------------------------------------------------ sources

    def choices(self) -> tuple[list[str], list[str]]:
        """The labels of the possible sources (the loaded files, else the built-in walk) and
        targets (the loaded files, the built-in humanoid, the made-up Mixamo A-pose)."""
        entries = self.viewer.entries
        sources = [e.name for e in entries] or [BUILTIN_WALK]
        targets = [e.name for e in entries] + [BUILTIN_TARGET, MADE_UP]
        return sources, list(dict.fromkeys(targets))

    def pair(self) -> tuple[Entry, Motion, Entry | None, Skeleton, str]:
        """(source entry, source motion, target entry or None, target skeleton, label): the
        chosen source and target (:attr:`source_choice`, :attr:`target_choice`), else the first
        loaded file onto another loaded file with a different skeleton, else onto the built-in
        humanoid, else (the built-in skeleton) onto the made-up target."""
        entries = self.viewer.entries
        by_name = {e.name: e for e in entries}
        src = by_name.get(self.source_choice)
        if src is None:
            src = entries[0] if entries else self.viewer.builtin_character()
        motion = common.head(src.motion, MAX_FRAMES)
        names = tuple(motion.skeleton.names)
        builtin = self.viewer.builtin_character()
        choice = self.target_choice
        if choice in by_name and choice != src.name:
            e = by_name[choice]
            return src, motion, e, e.skeleton, e.name
        if choice == BUILTIN_TARGET and tuple(builtin.skeleton.names) != names:
            return src, motion, builtin, builtin.skeleton, BUILTIN_TARGET
        if choice != MADE_UP:
            for e in entries:
                if tuple(e.skeleton.names) != names:
                    return src, motion, e, e.skeleton, e.name
            if tuple(builtin.skeleton.names) != names:
                return src, motion, builtin, builtin.skeleton, BUILTIN_TARGET
        target = made_up_target(builtin.skeleton)
        return src, motion, None, target, MADE_UP

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        from ...retarget import guess_mapping

        gui = self.viewer.gui
        src, motion, tgt_entry, target, label = self.pair()
        key = (id(src), id(tgt_entry), label)
        self.source_entry, self.source = src, motion
        self.target_entry, self.target, self.target_label = tgt_entry, target, label
        # a character's own rest posture (its bind pose) is the target's rest
        has_char = tgt_entry is not None and tgt_entry.character is not None
        self.target_arg = tgt_entry.character if has_char else target
        if key != self._pair_key or self.mapping is None:
            self._pair_key = key
            self.mapping = dict(guess_mapping(motion.skeleton, self.target_arg))
        self.source_choice, self.target_choice = src.name, label
        sources, targets = self.choices()
        self.source_pick = self.own(
            gui.add_dropdown(
                "Source", sources, initial_value=src.name if src.name in sources else sources[0]
            )
        )
        self.target_pick = self.own(gui.add_dropdown("Target", targets, initial_value=label))
        tnames = list(target.names)
        self.target_dd = self.own(gui.add_dropdown("Target joint", tnames, initial_value=tnames[0]))
        self.source_dd = self.own(
            gui.add_dropdown(
                "Driven by", [NONE, *motion.skeleton.names], initial_value=self._driver(tnames[0])
            )
        )
        self.guess_btn = self.own(gui.add_button("Guess the mapping (G)"))
        self.info = self.own(gui.add_markdown(""))
        self.table = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.target_dd.on_update(lambda _e: later(self._show_driver, delay=0.0))
        self.source_dd.on_update(lambda _e: later(self._driver_from_gui, delay=0.0))
        self.guess_btn.on_click(lambda _e: later(self.guess, delay=0.0))
        self.source_pick.on_update(
            lambda _e: later(self.choose, self.source_pick.value, self.target_choice, delay=0.0)
        )
        self.target_pick.on_update(
            lambda _e: later(self.choose, self.source_choice, self.target_pick.value, delay=0.0)
        )
        self.source_player: Player = self.add_player(
            common.derived(src, motion, f"source: {src.name}")
            if src.character is not None
            else Entry(f"source: {src.name}", [motion], None, height=src.height),
            "/app/rt_source",
            offset=(-BESIDE, 0.0, 0.0),
            colour=SOURCE_RGB,
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
            root_motion=False,
        )
        self.source_player.view.set_colour(SOURCE_RGB)
        self.result = self.retargeted()
        char = None if tgt_entry is None else tgt_entry.character
        height = tgt_entry.height if tgt_entry is not None else body_height(self.result)
        self.target_shown = Entry(f"target: {label}", [self.result], char, height=height)
        self.target_player: Player = self.add_player(
            self.target_shown,
            "/app/rt_target",
            offset=(BESIDE, 0.0, 0.0),
            skeleton=self.viewer.show_skeleton,
            mesh=self.viewer.show_mesh,
            root_motion=False,
        )
        self.target_player.view.set_colour(BODY_RGB)
        self.update()

    # ------------------------------------------------------------------ the retarget

    def retargeted(self) -> Motion:
        """The source on the target with the current mapping (an empty or bad mapping is
        shown as a message; the target then stands in its rest pose)."""
        from ...retarget import retarget, retarget_report

        try:
            out = retarget(self.source, self.target_arg, mapping=dict(self.mapping))
        except AnimkitError as exc:
            self.message = f"**Cannot retarget:** {exc}"
            self.report = None
            return rest_motion(self.target)
        self.message = ""
        try:
            self.report = retarget_report(self.source, out, dict(self.mapping))
        except AnimkitError as exc:
            self.report = None
            self.message = f"self-check failed: {exc}"
        return out

    def redo(self) -> None:
        """Retarget again (the mapping changed) and play on from the same time."""
        from ...action import Action

        self.result = self.retargeted()
        p = self.target_player
        t = p.action.elapsed
        self.target_shown.motions = [self.result]
        p.action = Action(self.result, loop=p.action.loop, root_motion=False)
        p.seek(t)
        self.update()

    def _driver(self, target_joint: str) -> str:
        return next((s for s, t in self.mapping.items() if t == target_joint), NONE)

    def set_driver(self, target_joint: str, source_joint: str | None) -> None:
        """Map ``source_joint`` (None: nothing) onto ``target_joint`` and retarget again."""
        if target_joint not in self.target.names:
            raise AnimkitError(f"target joint: {target_joint!r} is not in the target skeleton")
        if source_joint is not None and source_joint not in self.source.skeleton.names:
            raise AnimkitError(f"source joint: {source_joint!r} is not in the source skeleton")
        m = {s: t for s, t in self.mapping.items() if t != target_joint and s != source_joint}
        if source_joint is not None:
            m[source_joint] = target_joint
        self.mapping = m
        self.redo()

    def _show_driver(self) -> None:
        want = self._driver(self.target_dd.value)
        if self.source_dd.value != want:
            self.source_dd.value = want  # its callback then finds nothing to change

    def _driver_from_gui(self) -> None:
        tj, sj = self.target_dd.value, self.source_dd.value
        if self._driver(tj) != sj:
            self.set_driver(tj, None if sj == NONE else sj)

    def guess(self) -> None:
        """The mapping :func:`animkit.retarget.guess_mapping` gives."""
        from ...retarget import guess_mapping

        self.mapping = dict(guess_mapping(self.source.skeleton, self.target_arg))
        self._show_driver()
        self.redo()

    def choose(self, source: str | None, target: str | None) -> None:
        """Retarget another source onto another target (labels of :meth:`choices`)."""
        if (source, target) == (self.source_choice, self.target_choice):
            return
        self.source_choice, self.target_choice = source, target
        self.stop()
        self.start()
        self.seek(0.0)

    def on_key(self, key: str) -> None:
        if key == "G":
            self.guess()

    def entries_changed(self, added, removed) -> None:
        self.stop()
        self.start()

    # ------------------------------------------------------------------ drawing

    def _report_lines(self) -> list[str]:
        r = self.report
        if r is None:
            return []

        def cm(x: float) -> str:  # body heights per second as cm/s of a 1.7 m body
            return f"{x * 170:.1f} cm/s" if np.isfinite(x) else "n/a (no feet mapped)"

        if r.bones and np.isfinite(r.mean_direction_error):
            bones = (
                f"Bone directions: mean error **{r.mean_direction_error:.1f}°**, max "
                f"{r.max_direction_error:.1f}° over {r.bones} bones"
            )
        else:
            bones = "Bone directions: no mapped bones to compare"
        return [
            bones,
            f"Foot sliding: source {cm(r.source_sliding_rel)}, result "
            f"**{cm(r.result_sliding_rel)}** (at 1.7 m tall)",
        ]

    def update(self) -> None:
        if not hasattr(self, "table"):
            return
        lines = [
            f"**{self.source_entry.name}** ({len(self.source.skeleton)} joints) onto "
            f"**{self.target_label}** ({len(self.target)} joints): "
            f"{len(self.mapping)} joints mapped",
            *self._report_lines(),
        ]
        if self.message:
            lines.append(self.message)
        self.info.content = "  \n".join(lines)
        rows = ["| target joint | driven by |", "|---|---|"]
        for t in self.target.names:
            rows.append(f"| {t} | {self._driver(t)} |")
        self.table.content = "\n".join(rows)

    def display_changed(self) -> None:
        sk, me = self.viewer.show_skeleton, self.viewer.show_mesh
        for p in self.players:
            p.view.set_visible(sk, me)
            p.view.set_colour(p.view.colour)
            p.view.update(p.posture)

    def tracks(self) -> list[Track]:
        t = self.source_player.local_time()
        return [
            Track("source", float(self.source.duration), t),
            Track("target", float(self.result.duration), self.target_player.local_time()),
        ]

    def framing_points(self) -> NDArray | None:
        return np.concatenate([p.view.points for p in self.players])


APP = RetargetingApp
