"""Multiple-motion interpolation: a 2D parameter point dragged over the plane of a blend
space's examples (:class:`animkit.blending.BlendSpace`), the blended character playing in
place beside it, the weights shown."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...blending import BlendSpace, measure_parameters
from ..framework import App, CharacterView, Track
from . import _interp_common as common

ORDER = 60
METHODS = ("gradient_band", "barycentric", "rbf")
PLANE_X = (-1.3, 1.3)  # display metres: the parameter plane on the floor, around the character
PLANE_Z = (-1.3, 1.3)
PAD = 0.15  # of each parameter's range, around the examples


def builtin_space(viewer):
    """The built-in examples: idle, walk, run and wave, at (speed, wave) = (measured mean
    speed in m/s, 0 or 1): blending across the plane mixes walking speed and waving."""
    base, motions = common.builtin_sources(viewer)
    names = ["idle", "walk", "run", "wave"]
    ms = [motions[n] for n in names]
    params = np.array(
        [
            [measure_parameters(m)[0], 1.0 if n == "wave" else 0.0]
            for n, m in zip(names, ms, strict=True)
        ]
    )
    return base, ms, names, params, ("speed (m/s)", "wave")


def to_plane(u: NDArray) -> NDArray:
    """Normalised parameters ``(..., 2)`` in [0, 1] to floor points ``(..., 3)``."""
    u = np.asarray(u, dtype=float)
    x = PLANE_X[0] + u[..., 0] * (PLANE_X[1] - PLANE_X[0])
    z = PLANE_Z[1] - u[..., 1] * (PLANE_Z[1] - PLANE_Z[0])  # larger values away from the view
    return np.stack([x, np.full_like(x, 0.05), z], axis=-1)


def from_plane(point: NDArray) -> NDArray:
    """A floor point to normalised parameters (clamped to [0, 1])."""
    u0 = (point[0] - PLANE_X[0]) / (PLANE_X[1] - PLANE_X[0])
    u1 = (PLANE_Z[1] - point[2]) / (PLANE_Z[1] - PLANE_Z[0])
    return np.clip([u0, u1], 0.0, 1.0)


class MultipleInterpolationApp(App):
    name = "Multiple-motion interpolation"
    help = (
        "A blend space (`BlendSpace`): example motions at points of a parameter plane (the "
        "square on the floor the character stands on, each example a labelled dot). Drag the "
        "handle over the plane (or use the sliders) to move the parameter point; its weights "
        "(shown, and as the dots' colour, grey to magenta) blend the time-aligned examples, "
        "and the blended character plays in place. "
        "With three or more loaded motions on one skeleton they are the examples, at their "
        "measured speed and turn rate."
    )

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.note = ""
        self.method = METHODS[0]
        self.u: NDArray | None = None  # the parameter point, normalised to the plane
        self.phase = 0.0
        self.elapsed = 0.0
        self._cache: dict = {}

    def _examples(self):
        """The loaded motions on one skeleton (three or more) at their measured (speed, turn
        rate), unless two of them measure the same; else the built-in space."""
        self.note = ""
        group = common.same_skeleton_group(self.viewer.entries, 3, most=8)
        if group:
            base = group[0][0]
            ms = [common.head(m, 1200) for _, m in group]
            labels = [
                f"{e.name} {m.name}" if len(e.motions) > 1 and m.name else e.name for e, m in group
            ]
            params = np.stack([measure_parameters(m) for m in ms])
            span = np.ptp(params, axis=0)
            u = params / np.where(span > 1e-9, span, 1.0)
            d2 = np.sum((u[:, None] - u[None]) ** 2, axis=-1) + np.eye(len(u))
            if d2.min() > 1e-4:
                names = common.short_names(labels)
                return base, ms, names, params, ("speed", "turn rate (rad/s)")
            i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
            self.note = (
                f"{labels[i]} and {labels[j]} have the same speed and turn rate: "
                "the built-in examples are shown"
            )
        return builtin_space(self.viewer)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        gui, scene = self.viewer.gui, self.viewer.scene
        self.base, self.motions, self.names, self.params, self.axes = self._examples()
        key = tuple(id(m) for m in self.motions)
        if self._cache.get("examples") != key:
            self._cache = {"examples": key}
            self.u = None
        if "keys" not in self._cache:
            self._cache["keys"] = common.cycle_key_times(self.motions)
        self.keys_in, self.keys_how = self._cache["keys"]
        lo, hi = self.params.min(axis=0), self.params.max(axis=0)
        span = np.where(hi - lo > 1e-9, hi - lo, 1.0)
        self.lo, self.hi = lo - PAD * span, hi + PAD * span
        if self.u is None:  # start between the first two examples
            start = 0.5 * (self.params[0] + self.params[1]) + [0.0, 0.25 * span[1]]
            self.u = np.clip(self._normalise(start), 0.0, 1.0)
        self.method_dd = self.own(gui.add_dropdown("Weights", METHODS, initial_value=self.method))
        self.sliders = [
            self.own(
                gui.add_slider(
                    self.axes[i],
                    float(self.lo[i]),
                    float(self.hi[i]),
                    float((self.hi[i] - self.lo[i]) / 200),
                    float(self.point()[i]),
                )
            )
            for i in range(2)
        ]
        self.weights_md = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.method_dd.on_update(lambda _e: later(self._set_method, delay=0.0))
        for s in self.sliders:
            s.on_update(lambda _e: later(self._set_sliders, delay=0.0))
        self.space = self._space()
        # the plane of examples: a pale square, the examples as dots with labels
        corners = to_plane(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
        corners[:, 1] = 0.01
        self.own(
            scene.add_mesh_simple(
                "/app/mm_plane",
                corners.astype(np.float32),
                np.array([[0, 2, 1], [0, 3, 2], [0, 1, 2], [0, 2, 3]], dtype=np.uint32),
                color=(205, 235, 210),  # mint: not the character colours
                cast_shadow=False,
                receive_shadow=False,
            )
        )
        edges = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1) + np.array([0, 0.005, 0])
        self.own(
            scene.add_line_segments(
                "/app/mm_border", edges.astype(np.float32), (90, 90, 90), thickness=0.015
            )
        )
        ex = to_plane(self._normalise(self.params))
        self.dots = self.own(
            scene.add_point_cloud(
                "/app/mm_examples",
                ex.astype(np.float32),
                np.tile([[40, 40, 40]], (len(ex), 1)).astype(np.uint8),
                point_size=0.09,
                point_shape="circle",
            )
        )
        self.labels = [
            self.own(
                scene.add_label(
                    f"/app/mm_label{i}", n, position=tuple(p + np.array([0.0, 0.12, 0.0]))
                )
            )
            for i, (n, p) in enumerate(zip(self.names, ex, strict=True))
        ]
        self.entry = self._cache.get("entry")
        if self.entry is None:
            widest = self.motions[int(np.argmax(self.params[:, 0]))]  # the longest strides
            self.entry = self._cache["entry"] = common.derived(self.base, widest, "blend space")
        self.view = self.own(
            CharacterView(
                self.viewer,
                "/app/mm_blend",
                self.entry,
                skeleton=self.viewer.show_skeleton,
                mesh=self.viewer.show_mesh,
                recentre=False,
            )
        )
        self.gizmo = self.own(
            self.viewer.add_gizmo(
                "/app/mm_point",
                self._dragged,
                position=tuple(to_plane(self.u)),
                scale=0.35,
                rotate=False,
            )
        )
        self.update()

    def _normalise(self, p: NDArray) -> NDArray:
        return (np.asarray(p, dtype=float) - self.lo) / (self.hi - self.lo)

    def point(self) -> NDArray:
        """The parameter point ``(2,)`` (the examples' units)."""
        return self.lo + self.u * (self.hi - self.lo)

    def _space(self) -> BlendSpace:
        s = self._cache.get(("space", self.method))
        if s is None:
            s = BlendSpace(self.motions, self.params, self.method, key_times=self.keys_in)
            self._cache[("space", self.method)] = s
        return s

    # ------------------------------------------------------------------ controls
    def set_point(self, p, from_gizmo: bool = False) -> None:
        """Move the parameter point (the examples' units; clamped to the plane)."""
        self.u = np.clip(self._normalise(p), 0.0, 1.0)
        q = self.point()
        for s, v in zip(self.sliders, q, strict=True):
            if abs(float(s.value) - v) > 1e-9:
                s.value = float(v)
        if not from_gizmo:
            self.gizmo.set_pose(to_plane(self.u))
        self.update()

    def _set_sliders(self) -> None:
        p = np.array([float(s.value) for s in self.sliders])
        if np.max(np.abs(p - self.point())) > 1e-9:
            self.set_point(p)

    def _dragged(self, position, _wxyz, phase: str) -> None:
        self.set_point(self.lo + from_plane(position) * (self.hi - self.lo), from_gizmo=True)
        if phase == "end":
            self.gizmo.set_pose(to_plane(self.u))  # back onto the plane

    def _set_method(self) -> None:
        if self.method_dd.value != self.method:
            self.method = self.method_dd.value
            self.space = self._space()
            self.update()

    def display_changed(self) -> None:
        self.view.set_visible(self.viewer.show_skeleton, self.viewer.show_mesh)
        self.update()

    def entries_changed(self, added, removed) -> None:
        self.stop()
        self.start()

    # ------------------------------------------------------------------ time
    def duration(self) -> float:
        return max(float(self.space.duration(self.point())), 1e-3)

    def step(self, dt: float) -> None:
        """Advance the blend's phase: a cycle of the blend lasts its duration at the current
        point, so moving the point keeps the step going."""
        self.elapsed += dt
        self.phase = (self.phase + dt / self.duration()) % 1.0
        self.update()

    def seek(self, t: float) -> None:
        self.elapsed = float(t)
        self.phase = (float(t) / self.duration()) % 1.0
        self.update()

    def time(self) -> float:
        return self.elapsed

    def clock(self) -> tuple[float, float, float]:
        d = self.duration()
        return self.phase * d, d, float(self.motions[0].frame_time)

    def finished(self) -> bool:
        return False

    def reset(self) -> None:
        self.seek(0.0)

    # ------------------------------------------------------------------ drawing
    def weights(self) -> NDArray:
        """``(N,)`` the examples' weights at the point."""
        return self.space.weights(self.point())

    def update(self) -> None:
        w = self.weights()
        p = self.point()
        self.view.update(self.space.sample(p, self.phase * self.duration()))
        # grey to magenta: a weighted dot must not look like the character's orange-brown
        tint = np.array([[40, 40, 40]]) + w[:, None] * np.array([[200, -10, 200]])
        self.dots.colors = np.clip(tint, 0, 255).astype(np.uint8)
        for lab, n, x in zip(self.labels, self.names, w, strict=True):
            lab.text = f"{n} {x:.2f}"
        rows = " | ".join(f"{n} **{x:.2f}**" for n, x in zip(self.names, w, strict=True))
        self.weights_md.content = (
            f"Point ({p[0]:.2f}, {p[1]:.2f}) · {self.method}  \nWeights: {rows}  \n"
            f"Time alignment by {self.keys_how}" + (f"  \n*{self.note}*" if self.note else "")
        )

    def tracks(self) -> list[Track]:
        w = self.weights()
        seg = np.stack([np.diff(k) for k in self.keys_in])
        kb = np.concatenate([[0.0], np.cumsum(w @ seg)])
        d = self.duration()
        return [Track("blend", d, self.phase * d, keys=[float(k) for k in kb])]

    def framing_points(self) -> NDArray | None:
        # the plane around the character, as a box as tall as it: centred on the character
        plane = to_plane(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
        top = plane.copy()
        top[:, 1] = self.view.points[:, 1].max()
        return np.concatenate([self.view.points, plane, top])

    def pickable(self) -> list[CharacterView]:
        return [self.view]


APP = MultipleInterpolationApp
