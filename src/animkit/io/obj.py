"""Wavefront OBJ mesh reading (the course's geometry models; meshes to attach to skeletons).

Supports ``v`` (extra vertex-colour columns ignored), ``vt``, ``vn``, ``f`` with ``v``,
``v/vt``, ``v//vn`` and ``v/vt/vn`` references, negative (relative) indices, polygons (fan
triangulated), ``o``/``g``/``s``/``usemtl``/``mtllib`` lines (ignored), comments and line
continuations. Vertices that are used with different texture coordinates or normals are split,
so the result has one position, normal and UV per vertex, as renderers and skinning expect.
"""

from __future__ import annotations

import os
from os import PathLike

import numpy as np

from ..errors import ParseError
from ..skinning import Mesh
from ._files import read_bytes, stem

__all__ = ["parse_obj", "read_obj"]


def _floats(toks: list[str], n: int, path, line: int, what: str) -> list[float]:
    if len(toks) < n:
        raise ParseError(f"{what} needs {n} numbers, got {len(toks)}", path, line, what)
    try:
        vals = [float(t) for t in toks[:n]]
    except ValueError:
        raise ParseError(
            f"{what}: not a number in {' '.join(toks[:n])!r}", path, line, what
        ) from None
    if not all(np.isfinite(vals)):
        raise ParseError(f"{what}: non-finite value", path, line, what)
    return vals


def parse_obj(
    text: str | bytes, path: str | PathLike[str] | None = None, name: str | None = None
) -> Mesh:
    """Parse OBJ text into a :class:`~animkit.Mesh`."""
    spath = None if path is None else os.fspath(path)
    if isinstance(text, bytes):
        if b"\x00" in text:
            raise ParseError("binary data (NUL byte): not an OBJ text file", spath, 1)
        text = text.decode("utf-8", errors="replace")
    v: list[list[float]] = []
    vt: list[list[float]] = []
    vn: list[list[float]] = []
    corners: list[tuple[int, int, int]] = []  # (v, vt, vn), -1 = none
    tris: list[tuple[int, int, int]] = []
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    pending = ""
    corner_index: dict[tuple[int, int, int], int] = {}
    for ln, raw in enumerate(lines, 1):
        line = pending + raw.split("#", 1)[0]
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        toks = line.split()
        if not toks:
            continue
        key = toks[0]
        if key == "v":
            v.append(_floats(toks[1:], 3, spath, ln, "v"))
        elif key == "vt":
            vals = toks[1:]
            vt.append(
                _floats(vals, 2, spath, ln, "vt")
                if len(vals) >= 2
                else _floats([*vals, "0"], 2, spath, ln, "vt")
            )
        elif key == "vn":
            vn.append(_floats(toks[1:], 3, spath, ln, "vn"))
        elif key == "f":
            if len(toks) < 4:
                raise ParseError("a face needs at least 3 vertices", spath, ln, "f")
            face = []
            for ref in toks[1:]:
                parts = ref.split("/")
                if len(parts) > 3 or not parts[0]:
                    raise ParseError(f"bad face vertex {ref!r}", spath, ln, "f")
                ids = []
                for k, (part, pool) in enumerate(
                    zip(parts + [""] * (3 - len(parts)), (v, vt, vn), strict=True)
                ):
                    if not part:
                        ids.append(-1)
                        continue
                    try:
                        i = int(part)
                    except ValueError:
                        raise ParseError(f"bad index {part!r} in {ref!r}", spath, ln, "f") from None
                    i = i - 1 if i > 0 else len(pool) + i
                    if not 0 <= i < len(pool):
                        what = ("vertex", "texture coordinate", "normal")[k]
                        raise ParseError(
                            f"{what} index {part} out of range ({len(pool)} defined so far)",
                            spath,
                            ln,
                            "f",
                        )
                    ids.append(i)
                c = (ids[0], ids[1], ids[2])
                if c not in corner_index:
                    corner_index[c] = len(corners)
                    corners.append(c)
                face.append(corner_index[c])
            for k in range(1, len(face) - 1):
                tris.append((face[0], face[k], face[k + 1]))
        elif key in (
            "o",
            "g",
            "s",
            "usemtl",
            "mtllib",
            "l",
            "p",
            "vp",
            "cstype",
            "deg",
            "curv",
            "surf",
            "end",
        ):
            continue
        else:
            raise ParseError(f"unknown OBJ statement {key!r}", spath, ln, key)
    if not v:
        raise ParseError("no vertices", spath, len(lines), "v")
    pos = np.asarray(v, dtype=np.float64)
    if not corners:  # a point cloud
        return Mesh.make(name or stem(spath, "mesh"), pos, np.zeros((0, 3)))
    c = np.asarray(corners, dtype=np.int64)
    has_uv = np.all(c[:, 1] >= 0)
    has_n = np.all(c[:, 2] >= 0)
    tri = np.asarray(tris, dtype=np.int64)
    if not (has_uv and vt) and not (has_n and vn):
        # positions only: keep the file's vertices and their order
        return Mesh.make(name or stem(spath, "mesh"), pos, c[tri, 0])
    verts = pos[c[:, 0]]
    uvs = np.asarray(vt)[c[:, 1]] if has_uv and vt else None
    normals = None
    if has_n and vn:
        nn = np.asarray(vn)[c[:, 2]]
        ln_ = np.linalg.norm(nn, axis=-1, keepdims=True)
        normals = nn / np.where(ln_ > 0, ln_, 1.0)
    return Mesh.make(name or stem(spath, "mesh"), verts, tri, normals, uvs)


def read_obj(path: str | PathLike[str], *, name: str | None = None) -> Mesh:
    """Read an OBJ file."""
    spath = os.fspath(path)
    return parse_obj(read_bytes(spath), spath, name)
