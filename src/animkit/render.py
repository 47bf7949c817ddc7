"""Offscreen rendering of motions and characters to images, GIF, MP4 and a self-contained HTML
player, with no display.

The renderer draws with OpenGL 3.3 through moderngl on an EGL context (Mesa's llvmpipe
software rasteriser works headless). A frame is: a checkered floor (1 m tiles) with a planar
ground shadow of the character, the skinned meshes (CPU skinning, :mod:`animkit.skinning`),
and the skeleton as its real bones (cylinders) and joints (spheres). Meshes are drawn with the
file's base colour factor and texture. By default the camera follows the character with the
framing rule shared with the viewer (:mod:`animkit.framing`): fully in view, centred, at a
steady size, whatever the units or how far the clip travels.

The HTML output needs no renderer: a small canvas player with the joint positions embedded.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .errors import AnimkitError, MotionError
from .framing import Follower, direction_from_angles, frame_points
from .motion import KeyframeMotion, Motion

__all__ = [
    "BODY_COLOUR",
    "BONE_COLOUR",
    "CAMERA_MODES",
    "JOINT_COLOUR",
    "UP_AXES",
    "Camera",
    "RenderError",
    "Renderer",
    "Scene",
    "SceneMesh",
    "auto_camera",
    "render_motion",
    "skeleton_geometry",
    "up_rotation",
    "write_html_player",
]


class RenderError(AnimkitError, RuntimeError):
    """Offscreen rendering is not available or failed."""


BODY_COLOUR = (0.88, 0.52, 0.33)
BONE_COLOUR = (0.16, 0.42, 0.78)
JOINT_COLOUR = (0.95, 0.85, 0.25)


@dataclass
class Camera:
    """A look-at camera: ``eye`` and ``target`` in world coordinates, vertical ``fov`` in
    degrees."""

    eye: NDArray
    target: NDArray
    fov: float = 40.0
    up: NDArray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))

    def view(self) -> NDArray:
        f = np.asarray(self.target, float) - np.asarray(self.eye, float)
        f /= np.linalg.norm(f)
        s = np.cross(f, self.up)
        s /= max(np.linalg.norm(s), 1e-12)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.eye, float)
        return m

    def projection(self, aspect: float, near: float, far: float) -> NDArray:
        t = 1.0 / np.tan(np.deg2rad(self.fov) / 2)
        m = np.zeros((4, 4))
        m[0, 0] = t / aspect
        m[1, 1] = t
        m[2, 2] = (far + near) / (near - far)
        m[2, 3] = 2 * far * near / (near - far)
        m[3, 2] = -1.0
        return m


def auto_camera(
    points: NDArray,
    azimuth: float = 30.0,
    elevation: float = 15.0,
    fov: float = 40.0,
    aspect: float = 4 / 3,
    margin: float = 0.06,
) -> Camera:
    """A camera that sees all ``points (..., 3)`` from the given azimuth (degrees about +Y,
    0 = looking from +Z) and elevation, centred, with ``margin`` (a fraction of the image
    height) on every side: :func:`animkit.framing.frame_points`. With no finite point, a
    camera on the origin."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.size == 0:
        p = np.zeros((1, 3))
    eye, target = frame_points(
        p,
        fov_y=fov,
        aspect=aspect,
        direction=direction_from_angles(azimuth, elevation),
        margin=margin,
    )
    return Camera(eye, target, fov)


@dataclass
class SceneMesh:
    """Triangles to draw: ``vertices (V, 3)``, ``normals (V, 3)``, ``faces (T, 3)``, an RGB
    colour in [0, 1] (display values); ``shadow`` casts the ground shadow. With ``uvs (V, 2)``
    (glTF convention: origin at the image's top-left) and ``texture (H, W, 3|4) uint8``, the
    colour is the texture's times ``colour``."""

    vertices: NDArray
    normals: NDArray
    faces: NDArray
    colour: tuple[float, float, float] = BODY_COLOUR
    shadow: bool = True
    uvs: NDArray | None = None
    texture: NDArray | None = None


@dataclass
class Scene:
    meshes: list[SceneMesh] = field(default_factory=list)
    floor: bool = True
    floor_y: float = 0.0
    tile: float = 1.0


# ------------------------------------------------------------------------------ geometry


def _unit_cylinder(sides: int = 10) -> tuple[NDArray, NDArray, NDArray]:
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    v = np.concatenate([np.c_[ring, np.zeros(sides)], np.c_[ring, np.ones(sides)]])
    n = np.concatenate([np.c_[ring, np.zeros(sides)]] * 2)
    f = []
    for k in range(sides):
        k1 = (k + 1) % sides
        f += [(k, k1, sides + k1), (k, sides + k1, sides + k)]
    return v, n, np.asarray(f)


def _unit_sphere(subdiv: int = 1) -> tuple[NDArray, NDArray]:
    t = (1 + 5**0.5) / 2
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        float,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    for _ in range(subdiv):
        edges = {}
        verts = list(v)
        nf = []
        for tri in f:
            mids = []
            for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
                key = (min(a, b), max(a, b))
                if key not in edges:
                    edges[key] = len(verts)
                    verts.append((v[a] + v[b]) / 2)
                mids.append(edges[key])
            nf += [
                (tri[0], mids[0], mids[2]),
                (tri[1], mids[1], mids[0]),
                (tri[2], mids[2], mids[1]),
                tuple(mids),
            ]
        v = np.asarray(verts)
        f = np.asarray(nf)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v, f


_CYL = _unit_cylinder()
_SPH = _unit_sphere()


def skeleton_geometry(
    joints: NDArray,
    links: NDArray,
    radius: float,
    end_sites: NDArray | None = None,
    end_parents: NDArray | None = None,
    *,
    joints_shown: NDArray | None = None,
) -> tuple[SceneMesh, SceneMesh]:
    """Bones and joints as meshes, for one posture.

    Args:
        joints: ``(J, 3)`` world joint positions.
        links: ``(B, 2)`` ``(parent, child)`` joint indices of the bones to draw as cylinders
            (:func:`animkit.body.bone_links`), or a ``(J,)`` parent array (-1 for roots: every
            joint to its parent).
        radius: bone radius, world units (joints get 1.6 times it).
        end_sites, end_parents: ``(E, 3)`` end-site positions and ``(E,)`` their joints: a
            bone from each joint to its end sites.
        joints_shown: ``(K,)`` the joints to draw as spheres (default: all).
    Returns:
        ``(bones, joints)`` meshes.
    """
    lk = np.asarray(links, dtype=np.int64)
    if lk.ndim == 1:  # a parent array
        child = np.nonzero(lk >= 0)[0]
        lk = np.stack([lk[child], child], axis=1)
    lk = lk.reshape(-1, 2)
    segs = [(joints[p], joints[c]) for p, c in lk]
    if end_sites is not None and len(end_sites):
        segs += [(joints[p], e) for p, e in zip(end_parents, end_sites, strict=True)]
    cv, cn, cf = _CYL
    verts, norms, faces = [], [], []
    for a, b in segs:
        axis = b - a
        length = np.linalg.norm(axis)
        if length < 1e-9:
            continue
        z = axis / length
        helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, z)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        basis = np.stack([x * radius, y * radius, axis], axis=0)
        faces.append(cf + len(verts) * len(cv))
        verts.append(a + cv @ basis)
        norms.append(cn[:, :1] * x + cn[:, 1:2] * y)
    if verts:
        bones = SceneMesh(
            np.concatenate(verts), np.concatenate(norms), np.concatenate(faces), BONE_COLOUR
        )
    else:
        bones = SceneMesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3), int), BONE_COLOUR)
    sv, sf = _SPH
    r = 1.6 * radius
    shown = joints if joints_shown is None else joints[np.asarray(joints_shown, dtype=np.int64)]
    jv = (shown[:, None, :] + r * sv[None]).reshape(-1, 3)
    jn = np.broadcast_to(sv, (len(shown), *sv.shape)).reshape(-1, 3)
    jf = (sf[None] + (np.arange(len(shown)) * len(sv))[:, None, None]).reshape(-1, 3)
    return bones, SceneMesh(jv, jn, jf, JOINT_COLOUR)


# ------------------------------------------------------------------------------ GL renderer

_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 shadow;
uniform int mode;
in vec3 in_pos;
in vec3 in_nrm;
in vec2 in_uv;
out vec3 v_nrm;
out vec3 v_pos;
out vec2 v_uv;
void main() {
    vec4 p = vec4(in_pos, 1.0);
    if (mode == 2) p = shadow * p;
    v_nrm = in_nrm;
    v_uv = in_uv;
    v_pos = p.xyz / p.w;
    gl_Position = mvp * p;
}
"""
_FS = """
#version 330
uniform vec3 colour;
uniform vec3 light;
uniform int mode;
uniform float tile;
uniform vec3 eye;
uniform int textured;
uniform sampler2D tex;
in vec3 v_nrm;
in vec3 v_pos;
in vec2 v_uv;
out vec4 frag;
void main() {
    if (mode == 1 || mode == 2) {
        vec2 c = floor(v_pos.xz / tile);
        float check = mod(c.x + c.y, 2.0);
        float fade = clamp(1.0 - length(v_pos.xz - eye.xz) / (60.0 * tile), 0.0, 1.0);
        vec3 base = mix(vec3(0.80, 0.82, 0.85), vec3(0.68, 0.70, 0.74), check);
        vec3 floor_c = mix(vec3(0.93, 0.94, 0.96), base, fade);
        // the shadow is the floor colour darkened, opaque: overlapping triangles agree
        frag = vec4(mode == 2 ? floor_c * 0.7 : floor_c, 1.0);
        return;
    }
    vec3 n = normalize(v_nrm);
    if (!gl_FrontFacing) n = -n;
    float d = max(dot(n, light), 0.0);
    float fill = 0.35 + 0.15 * max(dot(n, vec3(0.0, 1.0, 0.0)), 0.0);
    vec3 albedo = colour;
    if (textured == 1) albedo *= texture(tex, v_uv).rgb;
    frag = vec4(albedo * (fill + 0.65 * d), 1.0);
}
"""


class Renderer:
    """An offscreen OpenGL renderer (moderngl, EGL). Reuse one for many frames.

    Raises:
        RenderError: when no EGL/OpenGL 3.3 context can be created (install Mesa's EGL
            drivers, e.g. Debian ``libegl1 libgl1-mesa-dri``).
    """

    def __init__(self, width: int = 640, height: int = 480) -> None:
        try:
            import moderngl
        except ImportError as exc:  # pragma: no cover - optional dependency
            raise RenderError(
                "offscreen rendering needs moderngl: pip install 'animkit[viewer]'"
            ) from exc
        if not (16 <= width <= 8192 and 16 <= height <= 8192):
            raise RenderError(f"image size {width}x{height} out of range (16..8192)")
        try:
            self.ctx = moderngl.create_context(standalone=True, backend="egl")
        except Exception as exc:
            raise RenderError(f"cannot create an EGL OpenGL context: {exc}") from None
        self.width, self.height = int(width), int(height)
        self.prog = self.ctx.program(vertex_shader=_VS, fragment_shader=_FS)
        self._textures: dict[int, tuple[NDArray, object]] = {}
        self.fbo = self.ctx.simple_framebuffer((self.width, self.height), components=4)
        size = 200.0
        floor = np.array(
            [[-size, 0, -size], [size, 0, -size], [size, 0, size], [-size, 0, size]], "f4"
        )
        self._floor = (
            floor,
            np.tile([0, 1, 0], (4, 1)).astype("f4"),
            np.array([[0, 2, 1], [0, 3, 2]], "i4"),
        )

    def release(self) -> None:
        for _, tex in self._textures.values():
            tex.release()
        self._textures.clear()
        self.ctx.release()

    def _texture(self, image: NDArray):
        """The GL texture of an ``(H, W, 3|4) uint8`` image, uploaded once per renderer (the
        image is kept referenced with it, so its id stays its own)."""
        import moderngl

        key = id(image)
        if key not in self._textures:
            img = np.ascontiguousarray(image, dtype=np.uint8)
            h, w, c = img.shape
            # the image's first row (glTF v = 0, its top) goes to t = 0
            tex = self.ctx.texture((w, h), c, img.tobytes(), alignment=1)
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = True
            self._textures[key] = (image, tex)
        return self._textures[key][1]

    def _draw(self, verts, norms, faces, mode: int, colour=(1, 1, 1), uvs=None, texture=None):
        if len(faces) == 0:
            return
        textured = mode == 0 and texture is not None and uvs is not None
        uv = np.asarray(uvs, float) if textured else np.zeros((len(verts), 2))
        vbo = self.ctx.buffer(np.ascontiguousarray(np.c_[verts, norms, uv], dtype="f4").tobytes())
        ibo = self.ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
        vao = self.ctx.vertex_array(
            self.prog, [(vbo, "3f 3f 2f", "in_pos", "in_nrm", "in_uv")], ibo
        )
        self.prog["mode"].value = mode
        self.prog["colour"].value = tuple(float(c) for c in colour)
        self.prog["textured"].value = int(textured)
        if textured:
            self._texture(texture).use(location=0)
            self.prog["tex"].value = 0
        vao.render()
        vao.release()
        vbo.release()
        ibo.release()

    def render(self, scene: Scene, camera: Camera) -> NDArray[np.uint8]:
        """``(H, W, 3)`` RGB image of ``scene``."""
        import moderngl

        ctx = self.ctx
        self.fbo.use()
        ctx.clear(0.93, 0.94, 0.96, 1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        dist = float(np.linalg.norm(camera.eye - camera.target))
        proj = camera.projection(self.width / self.height, max(dist * 0.01, 1e-3), dist * 50 + 100)
        mvp = proj @ camera.view()
        self.prog["mvp"].write(mvp.T.astype("f4").tobytes())
        light = np.array([0.4, 0.8, 0.45])
        light /= np.linalg.norm(light)
        self.prog["light"].value = tuple(light)
        self.prog["eye"].value = tuple(float(x) for x in camera.eye)
        self.prog["tile"].value = float(scene.tile)
        # planar projection onto the floor along the light
        y0 = scene.floor_y
        sh = np.eye(4)
        sh[1, :] = [0, 0, 0, y0]
        sh[0, 1] = -light[0] / light[1]
        sh[2, 1] = -light[2] / light[1]
        sh[0, 3] = light[0] / light[1] * y0
        sh[2, 3] = light[2] / light[1] * y0
        sh[1, 3] = y0 + 1e-3 * max(dist, 1.0)
        self.prog["shadow"].write(sh.T.astype("f4").tobytes())
        if scene.floor:
            fv, fn, ff = self._floor
            self._draw(
                fv * np.array([scene.tile, 1, scene.tile], "f4") + np.array([0, y0, 0], "f4"),
                fn,
                ff,
                1,
            )
            for m in scene.meshes:
                if m.shadow:
                    self._draw(m.vertices, m.normals, m.faces, 2)
        for m in scene.meshes:
            self._draw(m.vertices, m.normals, m.faces, 0, m.colour, m.uvs, m.texture)
        data = self.fbo.read(components=3, alignment=1)
        img = np.frombuffer(data, dtype=np.uint8).reshape(self.height, self.width, 3)
        return img[::-1].copy()


# ------------------------------------------------------------------------------ motions

UP_AXES = ("y", "z", "x", "-y", "-z", "-x")


def up_rotation(up: str | None) -> NDArray[np.float64]:
    """``(3, 3)`` rotation taking a file's ``up`` axis (``"y"``, ``"z"``, ``"x"``, ``"-y"``,
    ``"-z"``, ``"-x"``; ``None``: ``"y"``) to the renderer's +Y. ``"z"`` is the Blender/Z-up
    convention ``(x, y, z) -> (x, z, -y)``.

    Raises:
        RenderError: an unknown axis.
    """
    from .editing import up_axis_matrix

    try:
        return up_axis_matrix("y" if up is None else up).copy()
    except MotionError:
        raise RenderError(f"up axis must be one of {', '.join(UP_AXES)}, got {up!r}") from None


def _body_parts(motion: Motion) -> tuple[NDArray, NDArray]:
    """``(links (B, 2), body (K,))``: the real bones and the joints of the body (those on a
    bone, and the joint carrying the body). A root that stays put while its child carries the
    motion (Bandai's ``joint_Root``) is on neither list."""
    from .body import body_root, bone_links

    links = np.asarray(bone_links(motion), dtype=np.int64).reshape(-1, 2)
    body = np.unique(np.concatenate([links.ravel(), [int(body_root(motion))]]))
    return links, body


def _material_of(mesh) -> tuple[tuple[float, float, float], NDArray | None, NDArray | None]:
    """``(colour, uvs, texture)`` to draw a mesh with: the file's base colour factor (linear,
    shown as sRGB) and base colour texture with its UVs; the built-in body colour for a mesh
    with no material."""
    mat = getattr(mesh, "material", None)
    if mat is None:
        return BODY_COLOUR, None, None
    factor = np.asarray(getattr(mat, "base_color", (1.0, 1.0, 1.0, 1.0)), dtype=float)[:3]
    factor = np.clip(np.nan_to_num(factor, nan=1.0), 0.0, 1.0)
    colour = tuple(float(c) for c in _linear_to_srgb(factor))
    tex = getattr(mat, "texture", None)
    uvs = getattr(mesh, "uvs", None)
    if tex is None or uvs is None or len(uvs) != len(mesh.vertices):
        return colour, None, None
    tex = np.asarray(tex)
    if tex.ndim != 3 or tex.shape[2] not in (3, 4) or tex.dtype != np.uint8:
        return colour, None, None
    return colour, np.asarray(uvs, dtype=float), tex


def _linear_to_srgb(c: NDArray) -> NDArray:
    c = np.asarray(c, dtype=float)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


class _Frames:
    """The geometry of the frames to render, in the renderer's Y-up world: body joints, end
    sites and skinned vertices per frame, the meshes to draw and the points to frame."""

    def __init__(
        self,
        motion: Motion,
        character: object | None,
        frames: NDArray,
        skeleton: bool,
        skin: bool,
        rotation: NDArray,
    ) -> None:
        from .kinematics import end_site_positions

        m = motion
        sk = m.skeleton
        sub = m[np.asarray(frames, dtype=np.int64)] if len(frames) else m
        fk = sub.forward_kinematics()
        rot = np.asarray(rotation, dtype=float)
        self.links, self.body = _body_parts(m)
        self.positions = fk.positions @ rot.T  # (F, J, 3)
        es = end_site_positions(sk, fk) @ rot.T  # (F, E, 3)
        es_par = np.asarray(sk.end_site_parents, dtype=np.int64).reshape(-1)
        keep = np.isin(es_par, self.body)
        self.end_sites, self.end_parents = es[:, keep], es_par[keep]
        self.skeleton = skeleton
        self.skinned: list[tuple[NDArray, NDArray, NDArray, tuple, NDArray | None, NDArray | None]]
        self.skinned = []
        if skin and character is not None:
            from .skinning import linear_blend_skinning

            for sm, bones in zip(character.meshes, character.bone_matrices(sub), strict=True):
                mesh = sm.mesh.with_normals()
                pv, pn = linear_blend_skinning(
                    bones, sm.bone_indices, sm.bone_weights, mesh.vertices, mesh.normals
                )
                colour, uvs, tex = _material_of(sm.mesh)
                self.skinned.append((pv @ rot.T, pn @ rot.T, mesh.faces, colour, uvs, tex))
        body = self.positions[:, self.body]
        per_frame = np.ptp(body, axis=1) if body.shape[1] else np.zeros((len(body), 3))
        # the size of the figure: its height, or a share of its widest extent (a lying body)
        sizes = np.maximum(per_frame[:, 1], 0.3 * per_frame.max(axis=1)) if len(body) else [1.0]
        self.size = float(np.median(sizes)) if len(sizes) else 1.0
        if not np.isfinite(self.size) or self.size <= 0:
            self.size = 1.0
        self.radius = 0.012 * self.size

    def __len__(self) -> int:
        return len(self.positions)

    def points(self, k: int) -> NDArray:
        """``(N, 3)`` everything drawn in frame ``k`` that the camera must show."""
        centres = np.concatenate([self.positions[k, self.body], self.end_sites[k]])
        parts = [centres]
        if self.skeleton:  # the joints' spheres: their extent along each axis
            r = 1.6 * self.radius
            parts += [centres + r * e for e in np.concatenate([np.eye(3), -np.eye(3)])]
        parts += [pv[k] for pv, *_ in self.skinned]
        return np.concatenate([p.reshape(-1, 3) for p in parts])

    def lowest(self) -> float:
        """The lowest height reached by anything drawn, over all frames."""
        lo = [float(self.positions[:, self.body, 1].min())] if self.body.size else []
        lo += [float(pv[..., 1].min()) for pv, *_ in self.skinned if pv.size]
        return min(lo) if lo else 0.0

    def meshes(self, k: int) -> list[SceneMesh]:
        out = []
        for pv, pn, f, colour, uvs, tex in self.skinned:
            out.append(SceneMesh(pv[k], pn[k], f, colour, uvs=uvs, texture=tex))
        if self.skeleton:
            bones, joints = skeleton_geometry(
                self.positions[k],
                self.links,
                self.radius,
                self.end_sites[k],
                self.end_parents,
                joints_shown=self.body,
            )
            bones.shadow = not self.skinned
            joints.shadow = False
            out += [bones, joints]
        return out


class _Progress:
    """'rendering i/n frames (x fps)' on stderr, at most twice a second."""

    def __init__(self, n: int, enabled: bool) -> None:
        self.n = n
        self.enabled = enabled and n >= 20
        self.t0 = self.last = time.perf_counter()

    def update(self, i: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if i == self.n or now - self.last > 0.5:
            self.last = now
            rate = i / max(now - self.t0, 1e-9)
            sys.stderr.write(f"\rrendering {i}/{self.n} frames ({rate:.1f} fps)")
            if i == self.n:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _write_output(output: str, write: Callable[[str], None]) -> None:
    """Write a file atomically: ``write(tmp)`` fills a new file in the output's folder, which
    then replaces ``output``. The file gets the mode the umask gives a new file (``0o666 &
    ~umask``, like ``open(path, "w")``), or the mode of the file it replaces; every output
    format is written this way. On failure the old file stays and the temporary is removed."""
    path = os.path.abspath(output)
    folder, base = os.path.split(path)
    ext = os.path.splitext(base)[1]
    for _ in range(100):
        tmp = os.path.join(folder, f".{base}.{os.urandom(6).hex()}.tmp{ext}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        break
    else:  # pragma: no cover - 100 name collisions
        raise RenderError(f"cannot create a temporary file next to {output}")
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        try:  # keep the permissions of the file being replaced
            os.chmod(tmp, os.stat(path).st_mode & 0o7777)
        except FileNotFoundError:
            pass
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


CAMERA_MODES = ("follow", "fixed")


def render_motion(
    motion: Motion | KeyframeMotion,
    output: str,
    *,
    character: object | None = None,
    skeleton: bool = True,
    skin: bool = True,
    size: tuple[int, int] = (640, 480),
    fps: float | None = None,
    frames: Sequence[int] | None = None,
    sheet: int = 0,
    camera: Camera | None = None,
    camera_mode: str = "follow",
    azimuth: float = 30.0,
    elevation: float = 15.0,
    fov: float = 40.0,
    up: str | None = None,
    progress: bool = True,
) -> str:
    """Render a motion to ``output`` (``.png``, ``.gif``, ``.mp4`` or ``.html``).

    Args:
        motion: the motion (a keyframe motion is sampled at ``fps``, default 30).
        character: a :class:`~animkit.skinning.Character` whose skin to draw (the motion must
            be of its skeleton); meshes are drawn with their material's base colour factor
            and base colour texture, or the built-in body colour when they have none.
        skeleton, skin: what to draw. The skeleton is drawn as its real bones
            (:func:`animkit.body.bone_links`): a root that stays put while its child carries
            the body is not drawn.
        size: ``(width, height)`` pixels.
        fps: output frame rate for GIF/MP4/HTML (default: the motion's, at most 60).
        frames: frame indices to render (default: all, resampled to ``fps``).
        sheet: for PNG, a contact sheet of this many frames spread over the motion (0: one
            frame, the first of ``frames``).
        camera: a fixed camera (overrides ``camera_mode``).
        camera_mode: ``"follow"`` (default): the camera follows the character, keeping it
            fully in view and centred at a steady size (:class:`animkit.framing.Follower`);
            ``"fixed"``: one camera that frames everything the rendered frames reach.
        azimuth, elevation: the view direction, degrees (see
            :func:`animkit.framing.direction_from_angles`).
        fov: vertical field of view, degrees.
        up: the motion's (and character's) up axis, turned into +Y for drawing (``"z"`` for
            Z-up files; see :func:`up_rotation`). ``None``: already Y-up.
        progress: print progress on stderr for GIF/MP4.
    Returns:
        the path written. Every output format gets the same file mode (what the umask gives
        a new file), written atomically.
    Raises:
        RenderError: a bad output extension, frame, camera mode or up axis; no OpenGL.
    """
    if isinstance(motion, KeyframeMotion):
        motion = motion.to_motion(fps or 30.0)
    ext = os.path.splitext(output)[1].lower()
    if ext not in (".png", ".gif", ".mp4", ".html"):
        raise RenderError(f"output must be .png, .gif, .mp4 or .html, got {output!r}")
    if camera_mode not in CAMERA_MODES:
        raise RenderError(f"camera mode must be 'follow' or 'fixed', got {camera_mode!r}")
    rotation = up_rotation(up)
    out_fps = float(fps) if fps else min(motion.fps, 60.0)
    if frames is None:
        step = max(motion.fps / out_fps, 1e-9)
        idx = np.unique(np.round(np.arange(0, motion.num_frames, step)).astype(int))
        idx = idx[idx < motion.num_frames]
    else:
        idx = np.asarray(frames, dtype=int).reshape(-1)
        if len(idx) == 0:
            raise RenderError("no frames to render")
        if np.any((idx < 0) | (idx >= motion.num_frames)):
            raise RenderError(f"frame out of range for {motion.num_frames} frames")
    if ext == ".png":
        if sheet > 0:
            idx = np.unique(np.linspace(0, motion.num_frames - 1, sheet).round().astype(int))
        else:
            idx = idx[:1]
    if ext == ".html":
        write_html_player(motion, output, frames=idx, fps=out_fps, up=up, camera_mode=camera_mode)
        return output
    w, h = size
    geo = _Frames(motion, character, idx, skeleton, skin and character is not None, rotation)
    floor_y = geo.lowest()
    tile = float(10 ** np.round(np.log10(geo.size / 1.7)))
    framing = dict(fov_y=fov, aspect=w / h, direction=direction_from_angles(azimuth, elevation))
    if camera is not None:
        cameras: Callable[[int], Camera] = lambda k: camera  # noqa: E731
    elif camera_mode == "fixed" or len(idx) == 1:
        eye, target = frame_points(
            np.concatenate([geo.points(k) for k in range(len(geo))]), **framing
        )
        fixed = Camera(eye, target, fov)
        cameras = lambda k: fixed  # noqa: E731
    else:
        follower = Follower(**framing)
        times = idx * motion.frame_time

        def cameras(k: int) -> Camera:
            dt = float(times[k] - times[k - 1]) if k else 0.0
            eye, target = follower.update(geo.points(k), abs(dt))
            return Camera(eye, target, fov)

    renderer = Renderer(w, h)
    images = []
    bar = _Progress(len(idx), progress and ext in (".gif", ".mp4"))
    try:
        for k in range(len(idx)):
            scene = Scene(geo.meshes(k), floor=True, floor_y=floor_y, tile=tile)
            images.append(renderer.render(scene, cameras(k)))
            bar.update(k + 1)
    finally:
        renderer.release()
    if ext == ".png":
        from PIL import Image

        if sheet > 0 and len(images) > 1:
            cols = int(np.ceil(np.sqrt(len(images) * h / w)))
            rows = int(np.ceil(len(images) / cols))
            grid = np.full((rows * h, cols * w, 3), 255, np.uint8)
            for k, im in enumerate(images):
                r, c = divmod(k, cols)
                grid[r * h : (r + 1) * h, c * w : (c + 1) * w] = im
            picture = Image.fromarray(grid)
        else:
            picture = Image.fromarray(images[0])
        _write_output(output, lambda tmp: picture.save(tmp, format="PNG"))
    elif ext == ".gif":
        from PIL import Image

        frames_pil = [
            Image.fromarray(im).quantize(colors=256, method=Image.Quantize.MAXCOVERAGE)
            for im in images
        ]

        def write_gif(tmp: str) -> None:
            frames_pil[0].save(
                tmp,
                format="GIF",
                save_all=True,
                append_images=frames_pil[1:],
                duration=round(1000 / out_fps),
                loop=0,
            )

        _write_output(output, write_gif)
    else:  # mp4
        import imageio.v2 as imageio

        def write_mp4(tmp: str) -> None:
            with imageio.get_writer(
                tmp,
                format="FFMPEG",
                fps=out_fps,
                codec="libx264",
                quality=7,
                macro_block_size=8,
                ffmpeg_log_level="error",
            ) as wr:
                for im in images:
                    wr.append_data(im)

        _write_output(output, write_mp4)
    return output


# ------------------------------------------------------------------------------ HTML player


def _player_template() -> str:
    from importlib.resources import files

    return files("animkit").joinpath("player.html").read_text(encoding="utf-8")


def write_html_player(
    motion: Motion,
    output: str,
    *,
    frames: NDArray | None = None,
    fps: float = 30.0,
    size: tuple[int, int] = (800, 600),
    up: str | None = None,
    camera_mode: str = "follow",
) -> None:
    """A self-contained HTML page that plays the motion's skeleton offline (canvas 2D, no
    libraries): play/pause, a scrubbing slider, drag to orbit. It draws the real bones
    (:func:`animkit.body.bone_links`), turns the ``up`` axis into +Y (see :func:`up_rotation`)
    and follows the body (``camera_mode="follow"``) or frames all of it (``"fixed"``).

    The page embeds ``{"joints", "parents", "links", "body", "frames", "num_frames",
    "frame_time", "fps", "follow", "positions": [frame][joint][x, y, z]}`` (positions after the
    up rotation) in ``<script id="data" type="application/json">``."""
    if camera_mode not in CAMERA_MODES:
        raise RenderError(f"camera mode must be 'follow' or 'fixed', got {camera_mode!r}")
    rot = up_rotation(up)
    idx = np.arange(motion.num_frames) if frames is None else np.asarray(frames, dtype=int)
    pos = motion.joint_positions()[idx] @ rot.T
    links, body = _body_parts(motion)
    data = {
        "title": motion.name,
        "joints": list(motion.skeleton.names),
        "parents": [int(p) for p in motion.skeleton.parents],
        "links": links.tolist(),
        "body": body.tolist(),
        "frames": [int(i) for i in idx],
        "num_frames": motion.num_frames,
        "frame_time": motion.frame_time,
        "fps": float(fps),
        "follow": camera_mode == "follow",
        "positions": np.round(pos, 5).tolist(),
    }
    text = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    html = (
        _player_template()
        .replace("__TITLE__", _escape(motion.name or "motion"))
        .replace("__WIDTH__", str(int(size[0])))
        .replace("__HEIGHT__", str(int(size[1])))
        .replace("__DATA__", text)
    )
    payload = html.encode("utf-8")

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(payload)

    _write_output(output, write)


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
