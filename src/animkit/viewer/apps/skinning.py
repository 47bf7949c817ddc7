"""Skinning: the one-skin model deformed by linear blend skinning and dual-quaternion skinning
side by side, with a bone's weights shown as colours."""

from __future__ import annotations

import numpy as np

from ...action import Action
from ...rotations import quat_from_axis_angle, quat_mul
from ...skinning import dual_quaternion_skinning, linear_blend_skinning
from ..framework import BODY_RGB, App, Track

ORDER = 30


def _heat(w: np.ndarray) -> np.ndarray:
    """Blue (0) -> green -> red (1) colours, uint8 (V, 3)."""
    w = np.clip(w, 0.0, 1.0)[:, None]
    c = np.where(
        w < 0.5,
        (1 - 2 * w) * [40, 70, 220] + 2 * w * [60, 220, 90],
        (2 - 2 * w) * [60, 220, 90] + (2 * w - 1) * [235, 50, 40],
    )
    return c.astype(np.uint8)


class SkinningApp(App):
    name = "Skinning"
    help = (
        "The one-skin model: every vertex follows a weighted blend of its bones. Left: linear "
        "blend skinning (LBS); right: dual-quaternion skinning (DQS), which keeps volume where "
        "LBS collapses (twist a bone to see the candy-wrapper). Pick a bone to colour its weights "
        "(blue 0 to red 1). Uses the built-in character and every skinned glTF you load."
    )

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.choice: str | None = None
        self.bone_name: str | None = None
        self.twist_deg = 0.0
        self.show_weights = True
        self.action: Action | None = None

    def _subjects(self):
        skinned = [e for e in self.viewer.entries if e.character is not None and e.character.meshes]
        return skinned or [self.viewer.builtin_character()]

    def start(self) -> None:
        gui = self.viewer.gui
        candidates = self._subjects()
        labels = [e.name for e in candidates]
        if self.choice not in labels:
            self.choice = labels[0]
        self.pick = self.own(gui.add_dropdown("Character", labels, initial_value=self.choice))
        self.pick.on_update(lambda _: self.viewer.later(self._choose, self.pick.value))
        entry = candidates[labels.index(self.choice)]
        self.entry = entry
        names = list(entry.skeleton.names)
        default = next(
            (n for n in ("left_forearm", "LeftForeArm", "left_upper_arm") if n in names),
            names[min(1, len(names) - 1)],
        )
        if self.bone_name not in names:
            self.bone_name = default
        self.bone = self.own(
            gui.add_dropdown("Bone (weights)", names, initial_value=self.bone_name)
        )
        self.twist = self.own(
            gui.add_slider("Extra twist of the bone (deg)", -180, 180, 5, self.twist_deg)
        )
        self.show_w = self.own(gui.add_checkbox("Show weights", self.show_weights))
        self.bone.on_update(lambda _: self.viewer.later(self._set_bone, delay=0.0))
        self.show_w.on_update(lambda _: self.viewer.later(self._set_bone, delay=0.0))
        self.twist.on_update(lambda _: self.viewer.later(self._set_twist, delay=0.0))
        t = self.action.elapsed if self.action is not None else 0.0
        self.action = Action(entry.motion, loop=self.viewer.loop, root_motion=False)
        self.action.seek(t)
        scene = self.viewer.scene
        s = entry.display_scale
        start = entry.motion.root_positions[0] * s * [1.0, 0.0, 1.0]
        self.items = []
        self.pts = None
        self.points = []
        for label, method, dx in (("LBS", "lbs", -0.6), ("DQS", "dqs", 0.6)):
            offset = np.array([dx, 0.0, 0.0]) - start
            meshes = []
            for m_i, sm in enumerate(entry.character.meshes):
                meshes.append(
                    self.own(
                        scene.add_mesh_simple(
                            f"/app/skin_{method}_{m_i}",
                            (sm.mesh.vertices * s + offset).astype(np.float32),
                            sm.mesh.faces.astype(np.uint32),
                            color=BODY_RGB,
                            cast_shadow=not self.viewer.test_mode,
                            receive_shadow=False,
                        )
                    )
                )
            tag = self.own(scene.add_label(f"/app/skin_{method}_label", f"{label}: {entry.name}"))
            self.items.append((method, offset, meshes, tag))
        self._make_weights()
        self.seek(t)

    def _make_weights(self) -> None:
        if self.pts is not None:
            self.drop(self.pts)
            self.pts = None
        entry = self.entry
        if not (self.show_weights and self.bone_name in entry.skeleton.names):
            return
        sm = entry.character.meshes[0]
        j = entry.skeleton.index(self.bone_name)
        w = np.zeros(sm.mesh.num_vertices)
        for kk in range(sm.num_influences):
            w += np.where(sm.joints[sm.bone_indices[:, kk]] == j, sm.bone_weights[:, kk], 0.0)
        self.weighted = np.nonzero(w > 0.02)[0]  # only where the bone acts
        offset = self.items[0][1]
        self.pts = self.own(
            self.viewer.scene.add_point_cloud(
                "/app/skin_weights",
                (sm.mesh.vertices[self.weighted] * entry.display_scale + offset).astype(np.float32),
                _heat(w[self.weighted]),
                point_size=0.008,
                point_shape="circle",
            )
        )

    def _set_bone(self) -> None:
        self.bone_name = self.bone.value
        self.show_weights = bool(self.show_w.value)
        self._make_weights()
        self.update()

    def _set_twist(self) -> None:
        self.twist_deg = float(self.twist.value)
        self.update()

    def _choose(self, label: str) -> None:
        self.choice = label
        t = self.time()
        self.stop()
        self.start()
        self.seek(t)

    def entries_changed(self, added, removed) -> None:
        labels = [e.name for e in self._subjects()]
        if labels != list(self.pick.options) or self.choice not in labels:
            self._choose(self.choice if self.choice in labels else labels[0])

    def display_changed(self) -> None:
        pass  # this app always shows the meshes

    def step(self, dt: float) -> None:
        self.posture = self.action.step(dt)
        self.update()

    def seek(self, t: float) -> None:
        self.posture = self.action.seek(t)
        self.update()

    def time(self) -> float:
        return float(self.action.elapsed) if self.action is not None else 0.0

    def clock(self):
        clip = self.action.clip
        t = float(self.action.time - clip.start_time)
        return t, float(clip.duration), float(getattr(clip, "frame_time", None) or 1 / 30)

    def finished(self) -> bool:
        return self.action.finished

    def loop_changed(self, loop: bool) -> None:
        t = self.action.time - self.action.clip.start_time
        self.action.loop = loop
        self.seek(t)

    def tracks(self):
        return [Track(self.entry.name, self.clock()[1], self.clock()[0], keys=self.entry.keys)]

    def update(self) -> None:
        entry = self.entry
        char = entry.character
        pose = self.posture
        if self.twist_deg and self.bone_name in entry.skeleton.names:
            j = entry.skeleton.index(self.bone_name)
            kids = entry.skeleton.children(j)
            axis = entry.skeleton.offsets[kids[0]] if kids else np.array([1.0, 0, 0])
            if np.linalg.norm(axis) < 1e-9:
                axis = np.array([1.0, 0, 0])
            rot = np.array(pose.rotations)
            rot[j] = quat_mul(rot[j], quat_from_axis_angle(axis, np.deg2rad(self.twist_deg)))
            pose = type(pose)(
                pose.skeleton, rot, pose.root_position, pose.translations, pose.scales
            )
        s = entry.display_scale
        self.points = []
        for method, offset, meshes, tag in self.items:
            fn = linear_blend_skinning if method == "lbs" else dual_quaternion_skinning
            for h, sm, bones in zip(meshes, char.meshes, char.bone_matrices(pose), strict=True):
                v = fn(bones, sm.bone_indices, sm.bone_weights, sm.mesh.vertices) * s + offset
                h.vertices = v.astype(np.float32)
                self.points.append(v[:: max(1, len(v) // 1500)])
                if sm is char.meshes[0]:  # the label just above the head
                    top = v.max(axis=0)
                    tag.position = (
                        float(v[:, 0].mean()),
                        float(top[1]) + 0.08,
                        float(v[:, 2].mean()),
                    )
                if self.pts is not None and method == "lbs" and sm is char.meshes[0]:
                    self.pts.points = v[self.weighted].astype(np.float32)

    def framing_points(self):
        """Both skins as drawn now."""
        return np.concatenate(self.points) if self.points else None


APP = SkinningApp
