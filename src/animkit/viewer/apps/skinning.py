"""Skinning: the one-skin model deformed by linear blend skinning and dual-quaternion skinning
side by side, with a bone's weights shown as colours."""

from __future__ import annotations

import numpy as np

from ...rotations import quat_from_axis_angle, quat_mul
from ...skinning import dual_quaternion_skinning, linear_blend_skinning
from ..framework import BODY_RGB, App
from ..library import load_entry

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

    def _subjects(self):
        skinned = [
            e for e in self.viewer.shown_entries() if e.character is not None and e.character.meshes
        ]
        if not skinned:
            if not hasattr(self.viewer, "_builtin_character_entry"):
                self.viewer._builtin_character_entry = load_entry(
                    "builtin:character", "animkit humanoid"
                )
            skinned = [self.viewer._builtin_character_entry]
        return skinned

    def activate(self) -> None:
        gui = self.server.gui
        scene = self.server.scene
        candidates = self._subjects()
        labels = [e.name for e in candidates]
        chosen = getattr(self.viewer, "_skinning_choice", labels[0])
        if chosen not in labels:
            chosen = labels[0]
        self.pick = gui.add_dropdown("Character", labels, initial_value=chosen)
        self.pick.on_update(lambda _: self._choose(self.pick.value))
        self.handles.append(self.pick)
        self.subjects = [candidates[labels.index(chosen)]]
        first = self.subjects[0]
        names = list(first.skeleton.names)
        default = next(
            (n for n in ("left_forearm", "LeftForeArm", "left_upper_arm") if n in names),
            names[min(1, len(names) - 1)],
        )
        state = self.__dict__.setdefault("state", {})
        bone = state.get("bone", default)
        self.bone = gui.add_dropdown(
            "Bone (weights)", names, initial_value=bone if bone in names else default
        )
        self.twist = gui.add_slider(
            "Extra twist of the bone (deg)", -180, 180, 5, state.get("twist", 0)
        )
        self.show_w = gui.add_checkbox("Show weights", state.get("show", True))
        self.handles += [self.bone, self.twist, self.show_w]

        def changed(_event) -> None:
            state.update(bone=self.bone.value, twist=self.twist.value, show=self.show_w.value)
            self.viewer.later(self.viewer._refresh_app)

        self.bone.on_update(changed)
        self.show_w.on_update(changed)
        self.twist.on_update(lambda _: state.update(twist=self.twist.value))
        self.items = []
        for i, entry in enumerate(self.subjects):
            s = entry.display_scale
            char = entry.character
            base_x = (i - (len(self.subjects) - 1) / 2) * 2.6
            for k, (label, method, dx) in enumerate((("LBS", "lbs", -0.6), ("DQS", "dqs", 0.6))):
                offset = np.array([base_x + dx, 0.0, 0.0])
                meshes = []
                for m_i, sm in enumerate(char.meshes):
                    h = scene.add_mesh_simple(
                        f"/app/skin{i}_{method}_{m_i}",
                        (sm.mesh.vertices * s + offset).astype(np.float32),
                        sm.mesh.faces.astype(np.uint32),
                        color=BODY_RGB,
                        cast_shadow=not self.viewer.test_mode,
                        receive_shadow=False,
                    )
                    meshes.append(h)
                    self.handles.append(h)
                lab = scene.add_label(
                    f"/app/skin{i}_{method}_label",
                    f"{label}: {entry.name}",
                    position=tuple(offset + np.array([0.0, 1.95, 0.0])),
                )
                self.handles.append(lab)
                pts = None
                if k == 0 and self.show_w.value and self.bone.value in entry.skeleton.names:
                    sm = char.meshes[0]
                    j = entry.skeleton.index(self.bone.value)
                    w = np.zeros(sm.mesh.num_vertices)
                    for kk in range(sm.num_influences):
                        w += np.where(
                            sm.joints[sm.bone_indices[:, kk]] == j, sm.bone_weights[:, kk], 0.0
                        )
                    self.weighted = np.nonzero(w > 0.02)[0]  # only where the bone acts
                    pts = scene.add_point_cloud(
                        f"/app/skin{i}_weights",
                        (sm.mesh.vertices[self.weighted] * s + offset).astype(np.float32),
                        _heat(w[self.weighted]),
                        point_size=0.008,
                        point_shape="circle",
                    )
                    self.handles.append(pts)
                self.items.append((entry, method, offset, meshes, pts))

    def update(self, t: float) -> None:
        mode = "loop" if self.viewer.timeline.loop else "clamp"
        for entry, method, offset, meshes, pts in self.items:
            char = entry.character
            pose = entry.motion.posture_at(t, mode=mode)
            if self.twist.value and self.bone.value in entry.skeleton.names:
                j = entry.skeleton.index(self.bone.value)
                kids = entry.skeleton.children(j)
                axis = entry.skeleton.offsets[kids[0]] if kids else np.array([1.0, 0, 0])
                if np.linalg.norm(axis) < 1e-9:
                    axis = np.array([1.0, 0, 0])
                rot = np.array(pose.rotations)
                rot[j] = quat_mul(rot[j], quat_from_axis_angle(axis, np.deg2rad(self.twist.value)))
                pose = type(pose)(
                    pose.skeleton, rot, pose.root_position, pose.translations, pose.scales
                )
            s = entry.display_scale
            for h, sm, bones in zip(meshes, char.meshes, char.bone_matrices(pose), strict=True):
                fn = linear_blend_skinning if method == "lbs" else dual_quaternion_skinning
                v = fn(bones, sm.bone_indices, sm.bone_weights, sm.mesh.vertices) * s + offset
                h.vertices = v.astype(np.float32)
                if pts is not None and sm is char.meshes[0]:
                    pts.points = v[self.weighted].astype(np.float32)

    def _choose(self, label: str) -> None:
        self.viewer._skinning_choice = label
        self.viewer.later(self.viewer._refresh_app)

    def duration(self):
        subs = getattr(self, "subjects", None) or self._subjects()
        return max(e.motion.duration for e in subs), min(e.motion.frame_time for e in subs)

    def focus(self):
        return None


APP = SkinningApp
