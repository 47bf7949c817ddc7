"""Offscreen rendering of motions and characters to images, GIF, MP4 and a self-contained HTML
player, with no display.

The renderer draws with OpenGL 3.3 through moderngl on an EGL context (Mesa's llvmpipe
software rasteriser works headless). A frame is: a checkered floor (1 m tiles) with a planar
ground shadow of the character, the skinned meshes (CPU skinning, :mod:`animkit.skinning`),
and the skeleton as bones (cylinders) and joints (spheres). The camera frames everything the
motion reaches unless one is given.

The HTML output needs no renderer: a small canvas player with the joint positions embedded.
"""

from __future__ import annotations

import io
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .errors import AnimkitError
from .motion import KeyframeMotion, Motion

__all__ = [
    "Camera",
    "RenderError",
    "Renderer",
    "Scene",
    "SceneMesh",
    "auto_camera",
    "render_motion",
    "skeleton_geometry",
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
    margin: float = 1.15,
) -> Camera:
    """A camera that sees all ``points (..., 3)`` from the given azimuth (degrees about +Y,
    0 = looking from +Z) and elevation."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if p.size == 0:
        p = np.zeros((1, 3))
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    half = np.deg2rad(fov) / 2
    dist = margin * radius / np.sin(min(half, np.arctan(np.tan(half) * aspect)))
    az, el = np.deg2rad(azimuth), np.deg2rad(elevation)
    d = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    return Camera(centre + dist * d, centre, fov)


@dataclass
class SceneMesh:
    """Triangles to draw: ``vertices (V, 3)``, ``normals (V, 3)``, ``faces (T, 3)``, an RGB
    colour in [0, 1]; ``shadow`` casts the ground shadow."""

    vertices: NDArray
    normals: NDArray
    faces: NDArray
    colour: tuple[float, float, float] = BODY_COLOUR
    shadow: bool = True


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
    parents: NDArray,
    radius: float,
    end_sites: NDArray | None = None,
    end_parents: NDArray | None = None,
) -> tuple[SceneMesh, SceneMesh]:
    """Bones (cylinders from each joint to its parent and end sites) and joints (spheres) as
    meshes, for one posture: ``joints (J, 3)``."""
    segs = [(joints[parents[j]], joints[j]) for j in range(len(joints)) if parents[j] >= 0]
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
    jv = (joints[:, None, :] + r * sv[None]).reshape(-1, 3)
    jn = np.broadcast_to(sv, (len(joints), *sv.shape)).reshape(-1, 3)
    jf = (sf[None] + (np.arange(len(joints)) * len(sv))[:, None, None]).reshape(-1, 3)
    return bones, SceneMesh(jv, jn, jf, JOINT_COLOUR)


# ------------------------------------------------------------------------------ GL renderer

_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 shadow;
uniform int mode;
in vec3 in_pos;
in vec3 in_nrm;
out vec3 v_nrm;
out vec3 v_pos;
void main() {
    vec4 p = vec4(in_pos, 1.0);
    if (mode == 2) p = shadow * p;
    v_nrm = in_nrm;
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
in vec3 v_nrm;
in vec3 v_pos;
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
    frag = vec4(colour * (fill + 0.65 * d), 1.0);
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
        self.ctx.release()

    def _draw(self, verts, norms, faces, mode: int, colour=(1, 1, 1)):
        if len(faces) == 0:
            return
        vbo = self.ctx.buffer(np.ascontiguousarray(np.c_[verts, norms], dtype="f4").tobytes())
        ibo = self.ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
        vao = self.ctx.vertex_array(self.prog, [(vbo, "3f 3f", "in_pos", "in_nrm")], ibo)
        self.prog["mode"].value = mode
        self.prog["colour"].value = tuple(float(c) for c in colour)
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
            self._draw(m.vertices, m.normals, m.faces, 0, m.colour)
        data = self.fbo.read(components=3, alignment=1)
        img = np.frombuffer(data, dtype=np.uint8).reshape(self.height, self.width, 3)
        return img[::-1].copy()


# ------------------------------------------------------------------------------ motions


@dataclass
class _Subject:
    """What to draw for one motion: its skeleton and, optionally, a skinned character."""

    motion: Motion
    character: object | None = None  # animkit.skinning.Character


def _subject_frames(
    subject: _Subject, frames: NDArray, skeleton: bool, skin: bool, radius: float
) -> Callable[[int], list[SceneMesh]]:
    m = subject.motion
    sk = m.skeleton
    sub = m[np.asarray(frames, dtype=np.int64)] if len(frames) else m
    fk = sub.forward_kinematics()
    from .kinematics import end_site_positions

    es = end_site_positions(sk, fk)
    skinned = None
    if skin and subject.character is not None:
        char = subject.character
        skinned = []
        for sm, bones in zip(char.meshes, char.bone_matrices(sub), strict=True):
            mesh = sm.mesh.with_normals()
            from .skinning import linear_blend_skinning

            pv, pn = linear_blend_skinning(
                bones, sm.bone_indices, sm.bone_weights, mesh.vertices, mesh.normals
            )
            skinned.append((pv, pn, mesh.faces))

    def at(k: int) -> list[SceneMesh]:
        out = []
        if skinned is not None:
            for pv, pn, f in skinned:
                out.append(SceneMesh(pv[k], pn[k], f, BODY_COLOUR))
        if skeleton:
            bones, joints = skeleton_geometry(
                fk.positions[k], sk.parents, radius, es[k], sk.end_site_parents
            )
            bones.shadow = skinned is None
            joints.shadow = False
            out += [bones, joints]
        return out

    return at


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
    azimuth: float = 30.0,
    elevation: float = 15.0,
    progress: bool = True,
) -> str:
    """Render a motion to ``output`` (``.png``, ``.gif``, ``.mp4`` or ``.html``).

    Args:
        motion: the motion (a keyframe motion is sampled at ``fps``, default 30).
        character: a :class:`~animkit.skinning.Character` whose skin to draw (the motion must
            be of its skeleton).
        skeleton, skin: what to draw.
        size: ``(width, height)`` pixels.
        fps: output frame rate for GIF/MP4/HTML (default: the motion's, at most 60).
        frames: frame indices to render (default: all, resampled to ``fps``).
        sheet: for PNG, a contact sheet of this many frames spread over the motion (0: one
            frame, the first of ``frames``).
        camera: a fixed camera (default: framing every position the motion reaches).
    Returns:
        the path written.
    """
    from .io._atomic import atomic_write_bytes

    if isinstance(motion, KeyframeMotion):
        motion = motion.to_motion(fps or 30.0)
    ext = os.path.splitext(output)[1].lower()
    if ext not in (".png", ".gif", ".mp4", ".html"):
        raise RenderError(f"output must be .png, .gif, .mp4 or .html, got {output!r}")
    out_fps = float(fps) if fps else min(motion.fps, 60.0)
    if frames is None:
        step = max(motion.fps / out_fps, 1e-9)
        idx = np.unique(np.round(np.arange(0, motion.num_frames, step)).astype(int))
        idx = idx[idx < motion.num_frames]
    else:
        idx = np.asarray(frames, dtype=int)
        if np.any((idx < 0) | (idx >= motion.num_frames)):
            raise RenderError(f"frame out of range for {motion.num_frames} frames")
    if ext == ".png":
        if sheet > 0:
            idx = np.unique(np.linspace(0, motion.num_frames - 1, sheet).round().astype(int))
        else:
            idx = idx[:1]
    if ext == ".html":
        write_html_player(motion, output, frames=idx, fps=out_fps)
        return output
    w, h = size
    pos = motion.joint_positions()
    height = float(np.ptp(pos[..., 1]).max()) if pos.size else 1.0
    ext_all = np.ptp(pos.reshape(-1, 3), axis=0).max() if pos.size else 1.0
    radius = 0.012 * max(height, 0.3 * ext_all, 1e-6)
    subject = _Subject(motion, character)
    draw = _subject_frames(subject, idx, skeleton, skin and character is not None, radius)
    floor_y = float(np.min(pos[..., 1])) if pos.size else 0.0
    if character is not None and skin:
        floor_y = (
            min(floor_y, float(min(np.min(v[..., 1]) for v in character.skin(motion[int(idx[0])]))))
            if len(idx)
            else floor_y
        )
    tile = 10 ** np.round(np.log10(max(height, 1e-6) / 1.7)) if height > 0 else 1.0
    # frame the joints, the end sites (head top, fingertips) and, a little wider, the skin
    framed = np.concatenate([pos[idx], motion.end_site_positions()[idx]], axis=1)
    cams = camera or auto_camera(
        framed,
        azimuth,
        elevation,
        aspect=w / h,
        margin=1.3 if character is not None and skin else 1.15,
    )
    renderer = Renderer(w, h)
    images = []
    bar = _Progress(len(idx), progress and ext in (".gif", ".mp4"))
    try:
        for k in range(len(idx)):
            scene = Scene(draw(k), floor=True, floor_y=floor_y, tile=float(tile))
            images.append(renderer.render(scene, cams))
            bar.update(k + 1)
    finally:
        renderer.release()
    buf = io.BytesIO()
    if ext == ".png":
        from PIL import Image

        if sheet > 0 and len(images) > 1:
            cols = int(np.ceil(np.sqrt(len(images) * h / w)))
            rows = int(np.ceil(len(images) / cols))
            grid = np.full((rows * h, cols * w, 3), 255, np.uint8)
            for k, im in enumerate(images):
                r, c = divmod(k, cols)
                grid[r * h : (r + 1) * h, c * w : (c + 1) * w] = im
            Image.fromarray(grid).save(buf, format="PNG")
        else:
            Image.fromarray(images[0]).save(buf, format="PNG")
    elif ext == ".gif":
        from PIL import Image

        frames_pil = [
            Image.fromarray(im).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
            for im in images
        ]
        frames_pil[0].save(
            buf,
            format="GIF",
            save_all=True,
            append_images=frames_pil[1:],
            duration=round(1000 / out_fps),
            loop=0,
        )
    else:  # mp4
        import tempfile

        import imageio.v2 as imageio

        fd, tmp = tempfile.mkstemp(suffix=".mp4", dir=os.path.dirname(os.path.abspath(output)))
        os.close(fd)
        try:
            with imageio.get_writer(
                tmp,
                fps=out_fps,
                codec="libx264",
                quality=7,
                macro_block_size=8,
                ffmpeg_log_level="error",
            ) as wr:
                for im in images:
                    wr.append_data(im)
            os.replace(tmp, output)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return output
    atomic_write_bytes(output, buf.getvalue())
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
) -> None:
    """A self-contained HTML page that plays the motion's skeleton offline (canvas 2D, no
    libraries): play/pause, a scrubbing slider, drag to orbit."""
    from .io._atomic import atomic_write_text

    idx = np.arange(motion.num_frames) if frames is None else np.asarray(frames, dtype=int)
    pos = motion.joint_positions()[idx]
    data = {
        "title": motion.name,
        "joints": list(motion.skeleton.names),
        "parents": [int(p) for p in motion.skeleton.parents],
        "frames": [int(i) for i in idx],
        "num_frames": motion.num_frames,
        "frame_time": motion.frame_time,
        "fps": float(fps),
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
    atomic_write_text(output, html)


def _escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
