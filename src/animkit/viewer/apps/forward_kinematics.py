"""Forward kinematics: joint positions as spheres and every segment's frame as RGB axes over the
playing motion; click a joint to pick it and turn it with the gizmo."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...motion import Posture
from ...rotations import quat_inverse, quat_mul, quat_normalize
from ..framework import App, Click, Player

ORDER = 20
SPACING = 1.3


class ForwardKinematicsApp(App):
    name = "Forward kinematics"
    help = (
        "Each segment's world frame (red X, green Y, blue Z) and each joint's world position, "
        "computed by forward kinematics from the local joint rotations of the playing motion: "
        "`R_j = R_parent R(q_j)`, `x_j = x_parent + R_parent t_j`. **Click a joint** to pick "
        "it, then turn it with the gizmo: the turn is kept as an extra local rotation on top of "
        "the motion (**X** clears the turns)."
    )
    keys: ClassVar[dict[str, str]] = {"X": "Clear the joint turns"}

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.axes_length = 0.1
        self.ghost = False
        self.turns: dict[tuple[int, int], np.ndarray] = {}  # (entry uid, joint) -> local quat
        self.picked: tuple[Player, int] | None = None
        self._drag: tuple | None = None

    def start(self) -> None:
        gui, scene = self.viewer.gui, self.viewer.scene
        self.axes_slider = self.own(
            gui.add_slider("Axes length (m)", 0.02, 0.3, 0.01, self.axes_length)
        )
        self.ghost_cb = self.own(gui.add_checkbox("Show mesh (faded)", self.ghost))
        self.picked_md = self.own(gui.add_markdown("*Click a joint to pick it.*"))
        self.axes_slider.on_update(lambda _e: self.viewer.later(self._set_axes, delay=0.0))
        self.ghost_cb.on_update(lambda _e: self.viewer.later(self._set_ghost, delay=0.0))
        self.items = []
        entries = self.viewer.entries
        for i, entry in enumerate(entries):
            x = (i - (len(entries) - 1) / 2) * SPACING
            player = self.add_player(
                entry,
                f"/app/fk{entry.uid}",
                offset=(x, 0.0, 0.0),
                skeleton=True,
                mesh=self.ghost,
                opacity=0.35,
            )
            player.edit = lambda post, uid=entry.uid: self._turned(uid, post)
            n = len(entry.skeleton)
            axes = self.own(
                scene.add_batched_axes(
                    f"/app/fk{entry.uid}/frames",
                    np.tile([1.0, 0, 0, 0], (n, 1)),
                    np.zeros((n, 3)),
                    axes_length=self.axes_length,
                    axes_radius=self.axes_length * 0.06,
                )
            )
            spheres = self.own(
                scene.add_point_cloud(
                    f"/app/fk{entry.uid}/spheres",
                    np.zeros((n, 3)),
                    (250, 250, 250),
                    point_size=0.05,
                    point_shape="circle",
                )
            )
            self.items.append((player, axes, spheres))
        self.gizmo = None
        self.label = None
        self.picked = None

    # controls (incremental: no restart)
    def _set_axes(self) -> None:
        self.axes_length = float(self.axes_slider.value)
        for _, axes, _ in self.items:
            axes.axes_length = self.axes_length
            axes.axes_radius = self.axes_length * 0.06

    def _set_ghost(self) -> None:
        self.ghost = bool(self.ghost_cb.value)
        for p, _, _ in self.items:
            p.view.set_visible(True, self.ghost)
            p.view.update(p.posture)

    def display_changed(self) -> None:
        pass  # this app always shows the skeleton; the mesh follows its own checkbox

    def _turned(self, uid: int, posture: Posture) -> Posture:
        """The posture with the picked turns applied (extra local rotations)."""
        mine = [(j, q) for (u, j), q in self.turns.items() if u == uid]
        if not mine:
            return posture
        rot = np.array(posture.rotations)
        for j, q in mine:
            rot[j] = quat_mul(rot[j], q)
        return Posture(
            posture.skeleton, rot, posture.root_position, posture.translations, posture.scales
        )

    def update(self) -> None:
        for p, axes, spheres in self.items:
            frames = p.view.frames
            axes.batched_wxyzs = frames.quaternions
            axes.batched_positions = p.view.positions
            spheres.points = p.view.positions.astype(np.float32)
        if self.picked is not None and self._drag is None:
            p, j = self.picked
            self.gizmo.set_pose(p.view.positions[j], p.view.frames.quaternions[j])
            self.label.position = tuple(p.view.positions[j] + [0.0, 0.08, 0.0])

    def framing_points(self):
        """The joints, end sites and skin, and the tips of the drawn axes."""
        base = super().framing_points()
        if base is None:
            return None
        tips = [
            p.view.positions[:, None] + np.eye(3)[None] * self.axes_length * sign
            for p in self.players
            for sign in (1.0, -1.0)
        ]
        return np.concatenate([base, *(t.reshape(-1, 3) for t in tips)])

    # input
    def on_click(self, click: Click) -> None:
        if click.view is None:
            return
        player = next(p for p in self.players if p.view is click.view)
        j = int(click.joint)
        self.picked = (player, j)
        name = player.entry.skeleton.names[j]
        self.picked_md.content = f"Picked **{name}** of {player.entry.name}"
        scene = self.viewer.scene
        if self.gizmo is None:
            self.gizmo = self.own(
                self.viewer.add_gizmo("/app/fk_gizmo", self._turn, scale=0.2, translate=False)
            )
            self.label = self.own(scene.add_label("/app/fk_label", name))
        else:
            self.label.text = name
        self.update()

    def _turn(self, position, wxyz, phase: str) -> None:
        """Gizmo drag: the joint's world rotation follows the gizmo's turn since the grab."""
        if self.picked is None:
            return
        p, j = self.picked
        key = (p.entry.uid, j)
        if phase == "start" or self._drag is None:
            self._drag = (np.asarray(wxyz), p.view.frames.quaternions[j].copy())
        g0, w0 = self._drag
        world = quat_mul(quat_mul(wxyz, quat_inverse(g0)), w0)  # wanted world rotation
        parent = p.entry.skeleton.parents[j]
        frames = p.view.frames
        parent_world = frames.quaternions[parent] if parent >= 0 else np.array([1.0, 0, 0, 0])
        local = quat_mul(quat_inverse(parent_world), world)
        base = np.array(p.posture.rotations[j])  # drawn local rotation (motion + old turn)
        old = self.turns.get(key, np.array([1.0, 0, 0, 0]))
        motion_local = quat_mul(base, quat_inverse(old))
        self.turns[key] = quat_normalize(quat_mul(quat_inverse(motion_local), local))
        if phase == "end":
            self._drag = None
        p.seek(p.action.time)
        self.update()

    def on_key(self, key: str) -> None:
        if key == "X":
            self.turns.clear()
            self.seek(self.time())


APP = ForwardKinematicsApp
