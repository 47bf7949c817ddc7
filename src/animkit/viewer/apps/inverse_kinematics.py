"""Inverse kinematics (the course's IK app): pick an end effector and a base, drag the target,
choose the solver; pin hands and feet to pose a keyframe; or watch FABRIK's joint points alone.

Everything is shown on one character in its rest posture (the first loaded file, or the built-in
humanoid), lifted so its lowest point is 5 cm above the floor. Targets live in display metres;
the solvers (:class:`animkit.ik.Solver`, prepared once per effector / base / method) work in
the file's units.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ...errors import AnimkitError
from ...ik import METHODS, IKResult, Solver
from ...kinematics import end_site_positions, forward_kinematics
from ...motion import Posture
from ..framework import App, Click, Player, pick_joint

ORDER = 70

MODES = ("One effector", "Pin hands and feet", "FABRIK points")
CLICK_SETS = ("End effector", "Base")
ORIENTED = ("jacobian_transpose", "pinv", "dls", "analytic")  # methods taking orientations
EFFECTOR_RGB = (40, 200, 70)  # green, as in the course
BASE_RGB = (220, 40, 40)  # red
TARGET_RGB = (230, 60, 230)
POINTS_RGB = (20, 170, 220)
MESH_OPACITY = 0.55  # the skin is see-through: the joints and highlights show inside it
LIFT = 0.05  # display metres between the rest posture's lowest point and the floor
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


# ---------------------------------------------------------------------- pure helpers


def rest_posture(motion, scale: float) -> Posture:
    """The skeleton's rest posture (identity joint rotations, the root's orientation taken from
    the motion's first frame so a turned Z-up file stands), the root lifted so the lowest joint
    or end site is :data:`LIFT` display metres (``LIFT / scale`` file units) above y = 0."""
    sk = motion.skeleton
    rot = np.tile(IDENTITY, (len(sk), 1))
    rot[0] = motion.posture(0).rotations[0]
    first = motion.posture(0).root_position
    post = Posture(sk, rot, np.asarray(first, float), motion.posture(0).translations)
    frames = forward_kinematics(post)
    pts = frames.positions
    if sk.num_end_sites:
        pts = np.concatenate([pts, end_site_positions(sk, frames)])
    root = np.array(first, float)
    root[1] += LIFT / scale - float(pts[:, 1].min())
    return Posture(sk, rot, root, post.translations)


def limb_ends(names: Sequence[str]) -> dict[str, str]:
    """Hands and feet of a skeleton by name: ``{"left hand": joint name, ...}`` (the first
    joint, in skeleton order, whose name says side and part; missing parts are left out)."""
    out: dict[str, str] = {}
    parts = {"hand": ("hand", "wrist"), "foot": ("foot", "ankle")}
    for name in names:
        low = name.lower()
        if any(w in low for w in ("finger", "thumb", "index", "toe", "end")):
            continue
        if "left" in low or re.match(r"^l[_.\-]?[a-z]", low):
            side = "left"
        elif "right" in low or re.match(r"^r[_.\-]?[a-z]", low):
            side = "right"
        else:
            continue
        for part, words in parts.items():
            if any(w in low for w in words):
                out.setdefault(f"{side} {part}", name)
    return {k: out[k] for k in sorted(out)}


# ---------------------------------------------------------------------- the app


class _Removal:
    """Something the app undoes when it stops (an owned handle with ``remove``)."""

    def __init__(self, fn) -> None:
        self.remove = fn


class InverseKinematicsApp(App):
    """The IK app. State (kept across app switches): :attr:`mode`, :attr:`method`,
    :attr:`effector` / :attr:`base` (joint indices; base None = the root), :attr:`posture`
    (file units), :attr:`target` (display metres), :attr:`result` (the last
    :class:`animkit.ik.IKResult`), :attr:`pins` (pinned mode: part -> display position) and
    :attr:`keyframes` (postures stored in pinned mode)."""

    name = "Inverse kinematics"
    help = (
        "The character in its rest posture. **Click a joint** to make it the end effector "
        "(green); **B** then a click, or *Click sets: Base*, picks the base (red; default the "
        "root). **Drag the gizmo** to move the target: the chosen solver runs on every drag "
        "and shows its iterations and error. **E** adds the gizmo's orientation as a target "
        "(Jacobian methods, analytic). *Pin hands and feet* poses the whole body for a "
        "keyframe (drag the pins or the body); *FABRIK points* shows FABRIK's joint points "
        "alone. **R** resets."
    )
    keys: ClassVar[dict[str, str]] = {
        "B": "Next click sets the IK base",
        "E": "Orientation target on / off",
    }

    def __init__(self, viewer) -> None:
        super().__init__(viewer)
        self.mode = MODES[0]
        self.method = "dls"
        self.orient = False
        self.click_sets = CLICK_SETS[0]
        self._base_once = False
        self.effector: int | None = None
        self.base: int | None = None
        self.posture: Posture | None = None
        self.target: NDArray | None = None
        self.target_wxyz = IDENTITY.copy()
        self.result: IKResult | None = None
        self.solve_ms = 0.0
        self.pins: dict[str, NDArray] = {}
        self.keyframes: list[Posture] = []
        self.chain_points: NDArray | None = None  # FABRIK points mode, display metres
        self.chain_links = np.zeros((0, 2), dtype=int)
        self._points_base = 0
        self._points_it, self._points_err = 0, 0.0
        self.message = ""
        self._entry_uid: int | None = None
        self._solvers: dict[tuple, Solver] = {}

    # ------------------------------------------------------------------ setup

    def _entry(self):
        entries = self.viewer.entries
        return entries[0] if entries else self.viewer.builtin_character()

    def start(self) -> None:
        gui, scene = self.viewer.gui, self.viewer.scene
        entry = self._entry()
        if entry.uid != self._entry_uid:  # another character: start afresh
            self._entry_uid = entry.uid
            self._solvers = {}
            self.effector = self.base = None
            self.posture = None
            self.pins = {}
            self.keyframes = []
        self.scale = entry.display_scale
        self.rest = rest_posture(entry.motion, self.scale)
        if self.posture is None:
            self.posture = self.rest
        sk = entry.skeleton
        self.mode_dd = self.own(gui.add_dropdown("IK mode", MODES, initial_value=self.mode))
        self.method_dd = self.own(gui.add_dropdown("Solver", METHODS, initial_value=self.method))
        self.click_dd = self.own(
            gui.add_dropdown("Click sets", CLICK_SETS, initial_value=self.click_sets)
        )
        self.orient_cb = self.own(gui.add_checkbox("Orientation target", self.orient))
        self.effector_dd = self.own(
            gui.add_dropdown("End effector", sk.names, initial_value=sk.names[self._eff()])
        )
        base_names = ("(root)", *sk.names)
        self.base_dd = self.own(
            gui.add_dropdown(
                "Base",
                base_names,
                initial_value="(root)" if self.base is None else sk.names[self.base],
            )
        )
        self.store_btn = self.own(gui.add_button("Store keyframe"))
        self.info_md = self.own(gui.add_markdown(""))
        later = self.viewer.later
        self.mode_dd.on_update(lambda _e: later(self.set_mode, self.mode_dd.value, delay=0.0))
        self.method_dd.on_update(lambda _e: later(self.set_method, self.method_dd.value, delay=0.0))
        self.click_dd.on_update(lambda _e: setattr(self, "click_sets", self.click_dd.value))
        self.orient_cb.on_update(
            lambda _e: later(self.set_orientation, self.orient_cb.value, delay=0.0)
        )
        self.effector_dd.on_update(
            lambda _e: later(self._pick_from_gui, "effector", self.effector_dd.value, delay=0.0)
        )
        self.base_dd.on_update(
            lambda _e: later(self._pick_from_gui, "base", self.base_dd.value, delay=0.0)
        )
        self.store_btn.on_click(lambda _e: later(self.store_keyframe, delay=0.0))

        self.player: Player = self.add_player(
            entry, f"/app/ik{entry.uid}", mesh=True, opacity=MESH_OPACITY
        )
        self.player.edit = lambda _p: self.posture
        rest_frames = forward_kinematics(self.rest)
        body = self.player.view.body
        bx, _, bz = rest_frames.positions[body] * self.scale
        self.player.view.offset = np.array([-bx, 0.0, -bz])  # the body over the origin
        n = len(sk)
        self.eff_h = self.own(self._dot("/app/ik_effector", EFFECTOR_RGB, 0.07))
        self.base_h = self.own(self._dot("/app/ik_base", BASE_RGB, 0.07))
        self.target_h = self.own(self._dot("/app/ik_target_dot", TARGET_RGB, 0.04))
        self.points_h = self.own(self._dot("/app/ik_points", POINTS_RGB, 0.05, max(n, 1)))
        self.links_h = self.own(
            scene.add_line_segments(
                "/app/ik_links", np.zeros((max(n - 1, 1), 2, 3)), POINTS_RGB, thickness=0.012
            )
        )
        self.gizmos: dict[str, object] = {}

        def shift_clicked(event) -> None:  # shift-click: the base
            later(self.shift_click, event.ray_origin, event.ray_direction, delay=0.0)

        scene.on_click(modifier="shift")(shift_clicked)
        self.own(_Removal(lambda: scene.remove_click_callback(shift_clicked)))
        self._build_mode()

    def _dot(self, name: str, rgb, size: float, n: int = 1):
        return self.viewer.scene.add_point_cloud(
            name,
            np.zeros((n, 3), np.float32),
            rgb,
            point_size=size,
            point_shape="circle",
            precision="float32",
        )

    def _eff(self) -> int:
        """The end effector (default: a right hand, else the last joint)."""
        if self.effector is not None:
            return self.effector
        names = self._entry().skeleton.names
        ends = limb_ends(names)
        name = ends.get("right hand", ends.get("left hand", names[-1]))
        return names.index(name)

    # ------------------------------------------------------------------ coordinates

    def to_display(self, p: NDArray) -> NDArray:
        """File units -> display metres (the drawing's scale and offset)."""
        return np.asarray(p, float) * self.scale + self.player.view.offset

    def to_file(self, p: NDArray) -> NDArray:
        return (np.asarray(p, float) - self.player.view.offset) / self.scale

    def joint_positions(self, posture: Posture | None = None) -> NDArray:
        """``(J, 3)`` joint positions (display metres) of ``posture`` (default: the current)."""
        return self.to_display(forward_kinematics(posture or self.posture).positions)

    # ------------------------------------------------------------------ modes and controls

    def _clear_gizmos(self) -> None:
        for g in self.gizmos.values():
            self.drop(g)
        self.gizmos = {}

    def _gizmo(self, key: str, position, wxyz=None, rotate=False, scale=0.2):
        g = self.viewer.add_gizmo(
            f"/app/ik_gizmo_{re.sub(r'[^a-z0-9]', '_', key)}",
            lambda pos, q, phase, key=key: self.drag(key, pos, q, phase),
            position=tuple(position),
            wxyz=tuple(IDENTITY if wxyz is None else wxyz),
            scale=scale,
            rotate=rotate,
        )
        self.gizmos[key] = self.own(g)
        return g

    def _build_mode(self) -> None:
        """Gizmos, markers and visibility for the current mode."""
        self._clear_gizmos()
        self.effector = self._eff()
        pos = self.joint_positions()
        pinned = self.mode == MODES[1]
        points = self.mode == MODES[2]
        self.player.view.set_visible(not points, not points and self.viewer.show_mesh)
        self.player.posture = self.posture
        self.player.view.update(self.posture)
        for h in (self.effector_dd, self.base_dd, self.click_dd):
            h.disabled = pinned
        self.orient_cb.disabled = pinned or points
        self.store_btn.visible = pinned
        if pinned:
            ends = limb_ends(self._entry().skeleton.names)
            names = self._entry().skeleton.names
            for part, joint in ends.items():
                p = self.pins.get(part)
                if p is None:
                    p = self.pins[part] = pos[names.index(joint)].copy()
                self._gizmo(part, p, scale=0.15)
            body = self.player.view.body
            self._gizmo("body", pos[body], scale=0.25)
            if not ends:
                self.message = "No hands or feet found by name in this skeleton."
        else:
            frames = forward_kinematics(self.posture)
            if self.target is None:
                self.target = pos[self.effector].copy()
                self.target_wxyz = np.array(frames.quaternions[self.effector])
            self._gizmo(
                "target",
                self.target,
                self.target_wxyz,
                rotate=self.orient and not points and self.method in ORIENTED,
            )
            if points:
                self.chain_points = None
                self._solve_points()
        self.update()

    def set_mode(self, mode: str) -> None:
        """Switch between :data:`MODES`."""
        if mode not in MODES:
            raise AnimkitError(f"mode: expected one of {MODES}, got {mode!r}")
        self.mode = mode
        self.message = ""
        if self.mode_dd.value != mode:
            self.mode_dd.value = mode
        self._build_mode()

    def set_method(self, method: str) -> None:
        """Choose the solver (one of :data:`animkit.ik.METHODS`) and solve again."""
        if method not in METHODS:
            raise AnimkitError(f"method: expected one of {METHODS}, got {method!r}")
        self.method = method
        if self.method_dd.value != method:
            self.method_dd.value = method
        if self.mode == MODES[0]:
            self._build_mode()  # the gizmo's rotation ring depends on the method
            self.solve()
        elif self.mode == MODES[1]:
            self.solve()

    def set_orientation(self, on: bool) -> None:
        """Use the gizmo's orientation as the effector's orientation target too."""
        self.orient = bool(on)
        if self.orient_cb.value != self.orient:
            self.orient_cb.value = self.orient
        if self.orient and self.method not in ORIENTED:
            self.message = f"{self.method} takes position targets only: orientation not used."
        if self.mode == MODES[0]:
            self._build_mode()
            self.solve()

    def _pick_from_gui(self, which: str, name: str) -> None:
        names = self._entry().skeleton.names
        if which == "effector":
            if names.index(name) != self.effector:
                self.set_effector(names.index(name))
        else:
            j = None if name == "(root)" else names.index(name)
            if j != self.base:
                self.set_base(j)

    def set_effector(self, joint: int) -> None:
        """Make ``joint`` the end effector; the target starts on it (no jump)."""
        sk = self._entry().skeleton
        self.effector = int(joint)
        if self.base is not None and self.base not in sk.chain(self.effector):
            self.message = (
                f"Base {sk.names[self.base]!r} is not above {sk.names[self.effector]!r}: "
                "back to the root."
            )
            self.base = None
            self.base_dd.value = "(root)"
        else:
            self.message = ""
        if self.effector_dd.value != sk.names[self.effector]:
            self.effector_dd.value = sk.names[self.effector]
        self.target = None
        self.result = None
        self.chain_points = None
        self._build_mode()

    def set_base(self, joint: int | None) -> None:
        """Make ``joint`` (None: the root) the base of the chain, when it is above the end
        effector; otherwise the base stays and the page says why."""
        sk = self._entry().skeleton
        if joint is not None and (joint == self._eff() or joint not in sk.chain(self._eff())):
            self.message = (
                f"{sk.names[joint]!r} is not above the end effector "
                f"{sk.names[self._eff()]!r}: the base stays."
            )
            self.base_dd.value = "(root)" if self.base is None else sk.names[self.base]
            self.update()
            return
        self.base = None if joint is None or joint == 0 else int(joint)
        self.message = ""
        name = "(root)" if self.base is None else sk.names[self.base]
        if self.base_dd.value != name:
            self.base_dd.value = name
        self.chain_points = None
        if self.mode == MODES[2]:
            self._solve_points()
        self.update()

    def store_keyframe(self) -> None:
        """Keep the current posture (pinned mode) as a keyframe."""
        self.keyframes.append(self.posture)
        self.update()

    # ------------------------------------------------------------------ solving

    def solver(
        self, effectors: tuple[str, ...], oriented: bool, method: str | None = None
    ) -> Solver:
        """The prepared :class:`animkit.ik.Solver` for these effectors, the base and the
        method (default: the chosen one)."""
        sk = self._entry().skeleton
        method = method or self.method
        base = None if self.base is None or len(effectors) > 1 else sk.names[self.base]
        key = (effectors, base, method, oriented)
        s = self._solvers.get(key)
        if s is None:
            s = Solver(
                sk,
                effectors,
                method=method,
                base=base,
                orientations=effectors if oriented else None,
            )
            self._solvers[key] = s
        return s

    def solve(self) -> IKResult | None:
        """Solve for the current target(s) from the current posture (warm start); an IK error
        (e.g. analytic on a joint that ends no two-bone limb) is shown, not raised."""
        sk = self._entry().skeleton
        if self.mode == MODES[2]:
            self._solve_points()
            self.update()
            return None
        if self.mode == MODES[1]:
            ends = limb_ends(sk.names)
            names = tuple(ends[k] for k in ends)
            targets = {ends[k]: self.to_file(self.pins[k]) for k in ends if k in self.pins}
            oriented = False
        else:
            names = (sk.names[self._eff()],)
            targets = {names[0]: self.to_file(self.target)}
            oriented = self.orient and self.method in ORIENTED
        if not targets:
            return None
        t0 = time.perf_counter()
        try:
            solver = self.solver(names, oriented)
            result = solver.solve(
                self.posture,
                targets,
                orientations={names[0]: self.target_wxyz} if oriented else None,
            )
        except AnimkitError as exc:
            self.message = str(exc)
            self.result = None
            self.update()
            return None
        self.solve_ms = (time.perf_counter() - t0) * 1e3
        self.result = result
        self.posture = result.posture
        if self.message.startswith("method="):
            self.message = ""
        self.player.posture = self.posture
        self.player.view.update(self.posture)
        self.update()
        return result

    def _solve_points(self) -> None:
        """The library's FABRIK (``method="fabrik"``) from the current posture; its joint
        points of the last pass (:attr:`animkit.ik.IKResult.points`) are drawn alone, each
        linked to its parent joint's point."""
        sk = self._entry().skeleton
        eff = sk.names[self._eff()]
        if self.target is None:
            self.target = self.joint_positions()[self._eff()].copy()
        t0 = time.perf_counter()
        try:
            res = self.solver((eff,), False, "fabrik").solve(
                self.posture, {eff: self.to_file(self.target)}
            )
        except AnimkitError as exc:
            self.message = str(exc)
            self.chain_points = None
            return
        self.solve_ms = (time.perf_counter() - t0) * 1e3
        self.posture = res.posture  # hidden; the next solve starts from it
        if res.points is None:
            self.message = "this solver gives no FABRIK points"
            self.chain_points = None
            return
        self.chain_points = self.to_display(res.points)
        first: dict[str, int] = {}
        for k, n in enumerate(res.point_names):
            first.setdefault(n, k)
        links = []
        for k, n in enumerate(res.point_names):
            parent = int(sk.parents[sk.index(n)])
            if parent >= 0 and sk.names[parent] in first and first[sk.names[parent]] != k:
                links.append((first[sk.names[parent]], k))
        self.chain_links = np.array(links, dtype=int).reshape(-1, 2)
        base = sk.names[0 if self.base is None else self.base]
        self._points_base = first.get(base, 0)
        self._points_it, self._points_err = res.iterations, res.error * self.scale
        if self.message.startswith("method="):
            self.message = ""

    def set_target(self, key: str, position, wxyz=None) -> None:
        """Move a gizmo from code (a script, a test) and solve as its drag would: ``key`` as
        for :meth:`drag`, ``position`` display metres, ``wxyz`` (default: unchanged)."""
        g = self.gizmos[key]
        g.set_pose(position, wxyz)
        self.drag(key, position, g.wxyz if wxyz is None else wxyz)

    def drag(self, key: str, position, wxyz, phase: str = "update") -> None:
        """A gizmo moved (the callback its drags fire): ``key`` is "target", a pinned part
        ("left hand", ...) or "body"; ``position`` display metres, ``wxyz`` its rotation."""
        position = np.asarray(position, float)
        if key == "target":
            self.target = position
            self.target_wxyz = np.asarray(wxyz, float)
        elif key == "body":
            body = self.player.view.body
            now = self.joint_positions()[body]
            delta = (position - now) / self.scale
            self.posture = Posture(
                self.posture.skeleton,
                self.posture.rotations,
                self.posture.root_position + delta,
                self.posture.translations,
                self.posture.scales,
            )
        else:
            self.pins[key] = position
        self.solve()

    # ------------------------------------------------------------------ drawing and time

    def update(self) -> None:
        sk = self._entry().skeleton
        pos = self.joint_positions()
        points = self.mode == MODES[2]
        pinned = self.mode == MODES[1]
        eff = self._eff()
        base = 0 if self.base is None else self.base
        if points and self.chain_points is not None:
            ch = self.chain_points
            self.points_h.points = ch.astype(np.float32)
            if len(self.chain_links):
                segs = np.stack([ch[self.chain_links[:, 0]], ch[self.chain_links[:, 1]]], axis=1)
                self.links_h.points = segs.astype(np.float32)
            self.eff_h.points = ch[-1:].astype(np.float32)
            b = self._points_base
            self.base_h.points = ch[b : b + 1].astype(np.float32)
        else:
            self.eff_h.points = pos[eff : eff + 1].astype(np.float32)
            self.base_h.points = pos[base : base + 1].astype(np.float32)
        self.points_h.visible = self.links_h.visible = points
        self.eff_h.visible = self.base_h.visible = not pinned
        self.target_h.visible = not pinned
        if self.target is not None:
            self.target_h.points = self.target[None].astype(np.float32)
        if pinned and "body" in self.gizmos:
            self.gizmos["body"].set_pose(pos[self.player.view.body])
        self.info_md.content = self._info(sk)

    def _info(self, sk) -> str:
        lines = []
        if self.mode == MODES[1]:
            ends = limb_ends(sk.names)
            lines.append("Pinned: " + ", ".join(f"{k} ({v})" for k, v in ends.items()))
            lines.append(f"Keyframes stored: {len(self.keyframes)}")
        else:
            base = "(root)" if self.base is None else sk.names[self.base]
            lines.append(f"End effector **{sk.names[self._eff()]}** (green), base **{base}** (red)")
        if self.mode == MODES[2]:
            if self.chain_points is not None:
                lines.append(
                    f"FABRIK points: {self._points_it} iterations, "
                    f"error {self._points_err * 1e3:.2f} mm"
                )
        elif self.result is not None:
            r = self.result
            state = "reached" if r.converged else "not reached"
            lines.append(
                f"**{r.method}**: {r.iterations} iterations, "
                f"error {r.error * self.scale * 1e3:.2f} mm ({state}), {self.solve_ms:.1f} ms"
            )
            if r.orientation_errors:
                deg = np.rad2deg(max(r.orientation_errors.values()))
                lines.append(f"orientation error {deg:.2f} deg")
        else:
            lines.append("*Drag the gizmo to move the target.*")
        if self._base_once:
            lines.append("*Click a joint to make it the base.*")
        if self.message:
            lines.append(f"**Note:** {self.message}")
        return "\n\n".join(lines)

    def step(self, dt: float) -> None:
        """Nothing plays: the posture changes only by IK."""

    def seek(self, t: float) -> None:
        self.update()

    def clock(self) -> tuple[float, float, float]:
        return 0.0, 0.0, 1 / 30

    def time(self) -> float:
        return 0.0

    def finished(self) -> bool:
        return False

    def display_changed(self) -> None:
        points = self.mode == MODES[2]
        self.player.view.set_visible(
            self.viewer.show_skeleton and not points, self.viewer.show_mesh and not points
        )
        self.player.view.update(self.posture)

    def framing_points(self) -> NDArray | None:
        """The character (drawn or hidden), the target and the pins."""
        pts = [self.player.view.points, self.joint_positions(self.rest)]
        if self.target is not None:
            pts.append(self.target[None])
        if self.mode == MODES[1]:
            pts.extend(p[None] for p in self.pins.values())
        if self.mode == MODES[2] and self.chain_points is not None:
            pts.append(self.chain_points)
        return np.concatenate(pts)

    # ------------------------------------------------------------------ input

    def on_click(self, click: Click) -> None:
        if click.view is None or self.mode == MODES[1]:
            return
        if self._base_once or self.click_sets == CLICK_SETS[1]:
            self._base_once = False
            self.set_base(int(click.joint))
        else:
            self.set_effector(int(click.joint))

    def shift_click(self, origin, direction) -> None:
        """A shift-click along a ray (display metres): the joint it hits becomes the base."""
        if self.mode == MODES[1]:
            return
        view, joint = pick_joint(self.pickable(), origin, direction)
        if view is not None:
            self.set_base(int(joint))

    def on_key(self, key: str) -> None:
        if key == "B":
            self._base_once = not self._base_once
            self.update()
        elif key == "E":
            self.set_orientation(not self.orient)

    def reset(self) -> None:
        """Key R: the rest posture, the target back on the effector, pins on the limbs."""
        self.posture = self.rest
        self.target = None
        self.result = None
        self.pins = {}
        self.chain_points = None
        self.message = ""
        self._build_mode()


APP = InverseKinematicsApp
