"""Forward kinematics: joint positions as spheres and every segment's frame as RGB axes over the
playing motion."""

from __future__ import annotations

import numpy as np

from ..framework import App, CharacterView
from .playback import _Remover

ORDER = 20


class ForwardKinematicsApp(App):
    name = "Forward kinematics"
    help = (
        "Each segment's world frame (red X, green Y, blue Z) and each joint's world position, "
        "computed by forward kinematics from the local joint rotations of the playing motion: "
        "`R_j = R_parent R(q_j)`, `x_j = x_parent + R_parent t_j`."
    )

    def activate(self) -> None:
        gui = self.server.gui
        scene = self.server.scene
        self.items = []
        entries = self.viewer.shown_entries()
        state = self.__dict__.setdefault("state", {"axes": 0.1, "ghost": False})
        self.axes_size = gui.add_slider("Axes length (m)", 0.02, 0.3, 0.01, state["axes"])
        self.ghost = gui.add_checkbox("Show mesh (faded)", state["ghost"])
        self.handles += [self.axes_size, self.ghost]

        def changed(_event) -> None:
            state.update(axes=self.axes_size.value, ghost=self.ghost.value)
            self.viewer.later(self.viewer._refresh_app)

        self.axes_size.on_update(changed)
        self.ghost.on_update(changed)
        for i, entry in enumerate(entries):
            x = (i - (len(entries) - 1) / 2) * 1.3
            view = CharacterView(
                self.viewer,
                f"/app/fk{i}",
                entry,
                offset=(x, 0.0, 0.0),
                skeleton=True,
                mesh=self.ghost.value,
                opacity=0.35,
            )
            n = len(entry.skeleton)
            axes = scene.add_batched_axes(
                f"/app/fk{i}/frames",
                np.tile([1.0, 0, 0, 0], (n, 1)),
                np.zeros((n, 3)),
                axes_length=self.axes_size.value,
                axes_radius=self.axes_size.value * 0.06,
            )
            spheres = scene.add_point_cloud(
                f"/app/fk{i}/spheres",
                np.zeros((n, 3)),
                (250, 250, 250),
                point_size=0.05,
                point_shape="circle",
            )
            self.items.append((view, axes, spheres))
            self.handles += [_Remover(view), axes, spheres]

    def update(self, t: float) -> None:
        mode = "loop" if self.viewer.timeline.loop else "clamp"
        for view, axes, spheres in self.items:
            p = view.entry.motion.posture_at(t, mode=mode)
            frames = view.update(p)
            axes.batched_wxyzs = frames.quaternions
            pos = frames.positions * view.scale + view.offset
            axes.batched_positions = pos
            spheres.points = pos.astype(np.float32)

    def focus(self):
        if not self.items:
            return None
        pts = [
            v.entry.motion.posture_at(self.viewer.timeline.time).root_position * v.scale + v.offset
            for v, _, _ in self.items
        ]
        return np.mean(pts, axis=0)


APP = ForwardKinematicsApp
