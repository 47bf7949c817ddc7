"""glTF 2.0 reading and writing of skinned characters and their animations.

pygltflib reads and writes the container (JSON, GLB chunks), after a check of the GLB header
and chunk lengths that gives precise errors for truncated files; the accessors, node
transforms, skins and animation semantics are decoded here, following the specification:

* node transforms: ``matrix`` (decomposed into T R S) or ``translation/rotation/scale``;
* the skeleton is every node that is a skin joint, carries a mesh, or is an ancestor of one,
  in parent-before-child order from the scene roots; joint ``i``'s offset is the node's
  translation and the rest posture holds the nodes' rotations and scales;
* a skinned vertex is ``sum_k w_k (W[joint_k] @ IBM_k) v``; the skinned mesh node's own
  transform is ignored (spec 3.7.3); a mesh without a skin moves rigidly with its node;
* ``JOINTS_n/WEIGHTS_n`` sets beyond 4 influences are all used; weights are renormalised with a
  warning where they do not sum to 1 (as three.js and Blender do);
* accessors: every component type, ``normalized`` integers, byte strides, sparse accessors,
  accessors without a buffer view (zeros);
* animations: ``LINEAR``, ``STEP`` and ``CUBICSPLINE`` samplers on translation, rotation and
  scale become :class:`~animkit.Track` objects of a :class:`~animkit.KeyframeMotion` (joints a
  clip does not animate hold the rest posture); morph-target weights are skipped with a
  warning.

Errors name the field that is wrong (``accessors[3].bufferView``, ``skins[0].joints[5]``...).
glTF's conventions match animkit's (Y-up, metres, quaternions stored x, y, z, w and converted
to w, x, y, z here).
"""

from __future__ import annotations

import base64
import json
import os
import struct
import warnings
from os import PathLike
from typing import Any

import numpy as np
import pygltflib
from numpy.typing import NDArray

from ..errors import AnimkitWarning, ParseError
from ..motion import KeyframeMotion, Motion, Posture, Track
from ..rotations import matrix_to_quat, quat_normalize
from ..skeleton import Skeleton
from ..skinning import Character, Material, Mesh, SkinnedMesh, SkinningError
from ._files import read_bytes, stem

__all__ = ["parse_glb_bytes", "read_gltf", "write_gltf"]

_COMPONENT = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MAX_BYTES = 1 << 31


class _Reader:
    """Decodes a parsed glTF document with its buffers."""

    def __init__(self, doc: dict, buffers: list[bytes], path: str | None) -> None:
        self.doc = doc
        self.buffers = buffers
        self.path = path
        self._cache: dict[int, NDArray] = {}
        self._materials: dict[int, tuple[Material, int]] = {}
        self.notes: dict[str, list[str]] = {}

    def note(self, kind: str, where: str) -> None:
        """Record a recoverable problem; :meth:`warn_grouped` reports each kind once."""
        self.notes.setdefault(kind, []).append(where)

    def warn_grouped(self) -> None:
        """One :class:`AnimkitWarning` per kind of problem, with its count and the first few
        places (a file with 12 morph-target primitives gives one line, not 12)."""
        for kind, wheres in self.notes.items():
            shown = ", ".join(wheres[:3]) + (
                f" and {len(wheres) - 3} more" if len(wheres) > 3 else ""
            )
            count = f"{len(wheres)} x " if len(wheres) > 1 else ""
            warnings.warn(f"{self.path}: {count}{kind} ({shown})", AnimkitWarning, stacklevel=4)
        self.notes = {}

    def error(self, reason: str, field: str) -> ParseError:
        return ParseError(reason, self.path, None, field)

    def items(self, key: str) -> list[dict]:
        v = self.doc.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise self.error(f"'{key}' must be an array of objects", key)
        return v

    def index(self, value: Any, key: str, field: str) -> int:
        n = len(self.items(key))
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < n:
            raise self.error(f"index {value!r} out of range (there are {n} {key})", field)
        return value

    # -------------------------------------------------------------------- accessors

    def _view_bytes(self, view_index: int, field: str) -> tuple[memoryview, int]:
        views = self.items("bufferViews")
        vi = self.index(view_index, "bufferViews", field)
        view = views[vi]
        bi = self.index(view.get("buffer"), "buffers", f"bufferViews[{vi}].buffer")
        buf = self.buffers[bi]
        off = view.get("byteOffset", 0)
        length = view.get("byteLength")
        if not isinstance(off, int) or off < 0 or not isinstance(length, int) or length < 0:
            raise self.error(
                "byteOffset/byteLength must be non-negative integers", f"bufferViews[{vi}]"
            )
        if off + length > len(buf):
            raise self.error(
                f"ends at byte {off + length} but buffer {bi} has {len(buf)} bytes",
                f"bufferViews[{vi}]",
            )
        stride = view.get("byteStride", 0) or 0
        return memoryview(buf)[off : off + length], int(stride)

    def accessor(self, index: Any, field: str) -> NDArray:
        """``(count, ncomp)`` float64 (normalized ints scaled) or the integer array."""
        ai = self.index(index, "accessors", field)
        if ai in self._cache:
            return self._cache[ai]
        acc = self.items("accessors")[ai]
        where = f"accessors[{ai}]"
        ctype = acc.get("componentType")
        if ctype not in _COMPONENT:
            raise self.error(f"unknown componentType {ctype!r}", f"{where}.componentType")
        kind = acc.get("type")
        if kind not in _NCOMP:
            raise self.error(f"unknown type {kind!r}", f"{where}.type")
        count = acc.get("count")
        if not isinstance(count, int) or count < 1 or count > _MAX_BYTES:
            raise self.error(f"count must be a positive integer, got {count!r}", f"{where}.count")
        dt = np.dtype(_COMPONENT[ctype]).newbyteorder("<")
        nc = _NCOMP[kind]
        if kind in ("MAT2", "MAT3") and dt.itemsize < 4:
            raise self.error(
                "MAT2/MAT3 of 8- or 16-bit components (column padding) are not supported", where
            )
        elem = dt.itemsize * nc
        if "bufferView" in acc:
            data, stride = self._view_bytes(acc["bufferView"], f"{where}.bufferView")
            off = acc.get("byteOffset", 0)
            if not isinstance(off, int) or off < 0:
                raise self.error("byteOffset must be a non-negative integer", f"{where}.byteOffset")
            stride = stride or elem
            if stride < elem or stride % dt.itemsize:
                raise self.error(
                    f"byteStride {stride} does not fit {kind} of {dt}", f"{where}.bufferView"
                )
            need = off + stride * (count - 1) + elem
            if need > len(data):
                raise self.error(f"needs {need} bytes but its buffer view has {len(data)}", where)
            raw = np.ndarray(
                (count, nc), dtype=dt, buffer=data, offset=off, strides=(stride, dt.itemsize)
            )
            arr = np.array(raw)
        else:
            arr = np.zeros((count, nc), dtype=dt)
        sparse = acc.get("sparse")
        if sparse is not None:
            arr = self._apply_sparse(arr, sparse, where)
        if acc.get("normalized"):
            if dt.kind not in "iu" or dt.itemsize > 2:
                raise self.error("only 8/16-bit integers can be normalized", f"{where}.normalized")
            info = np.iinfo(dt)
            arr = np.maximum(arr.astype(np.float64) / info.max, -1.0)
        elif dt.kind == "f":
            arr = arr.astype(np.float64)
        self._cache[ai] = arr
        return arr

    def _apply_sparse(self, arr: NDArray, sparse: dict, where: str) -> NDArray:
        n = sparse.get("count")
        if not isinstance(n, int) or not 0 < n <= len(arr):
            raise self.error(f"sparse count {n!r} out of range", f"{where}.sparse.count")
        ind = sparse.get("indices", {})
        val = sparse.get("values", {})
        ict = ind.get("componentType")
        if ict not in (5121, 5123, 5125):
            raise self.error("sparse indices must be unsigned integers", f"{where}.sparse.indices")
        idt = np.dtype(_COMPONENT[ict]).newbyteorder("<")
        data, _ = self._view_bytes(ind.get("bufferView"), f"{where}.sparse.indices.bufferView")
        ioff = ind.get("byteOffset", 0)
        if ioff + n * idt.itemsize > len(data):
            raise self.error("sparse indices run past their buffer view", f"{where}.sparse.indices")
        idx = np.frombuffer(data, dtype=idt, count=n, offset=ioff).astype(np.int64)
        if idx.max() >= len(arr) or np.any(np.diff(idx) <= 0):
            raise self.error(
                "sparse indices must be increasing and < count", f"{where}.sparse.indices"
            )
        vdata, _ = self._view_bytes(val.get("bufferView"), f"{where}.sparse.values.bufferView")
        voff = val.get("byteOffset", 0)
        nbytes = n * arr.shape[1] * arr.dtype.itemsize
        if voff + nbytes > len(vdata):
            raise self.error("sparse values run past their buffer view", f"{where}.sparse.values")
        vals = np.frombuffer(vdata, dtype=arr.dtype, count=n * arr.shape[1], offset=voff).reshape(
            n, -1
        )
        arr = arr.copy()
        arr[idx] = vals
        return arr

    def floats(self, index: Any, field: str, ncomp: int) -> NDArray:
        a = self.accessor(index, field)
        if a.shape[1] != ncomp:
            raise self.error(f"expected {ncomp} components per element, got {a.shape[1]}", field)
        a = a.astype(np.float64)
        if not np.all(np.isfinite(a)):
            row = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise self.error(f"non-finite value in element {row}", field)
        return a

    # -------------------------------------------------------------------- materials

    def material(self, index: Any, field: str) -> tuple[Material, int]:
        """The :class:`Material` of ``materials[index]`` and the ``TEXCOORD_n`` set its base
        colour texture uses (0 when it has none)."""
        mi = self.index(index, "materials", field)
        if mi in self._materials:
            return self._materials[mi]
        mat = self.items("materials")[mi]
        where = f"materials[{mi}]"
        pbr = mat.get("pbrMetallicRoughness") or {}
        if not isinstance(pbr, dict):
            raise self.error("must be an object", f"{where}.pbrMetallicRoughness")
        factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])
        try:
            c = np.asarray(factor, dtype=np.float64)
        except (TypeError, ValueError):
            c = np.zeros(0)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise self.error(
                f"must be 4 finite numbers, got {factor!r}",
                f"{where}.pbrMetallicRoughness.baseColorFactor",
            )
        tex = None
        coord = 0
        info = pbr.get("baseColorTexture")
        if info is not None:
            tfield = f"{where}.pbrMetallicRoughness.baseColorTexture"
            if not isinstance(info, dict):
                raise self.error("must be an object", tfield)
            coord = info.get("texCoord", 0)
            if not isinstance(coord, int) or isinstance(coord, bool) or coord < 0:
                raise self.error(f"texCoord must be a set number, got {coord!r}", tfield)
            ti = self.index(info.get("index"), "textures", f"{tfield}.index")
            source = self.items("textures")[ti].get("source")
            if source is None:
                self.note(
                    "texture without an image source (an extension's?): drawn in the base colour",
                    f"textures[{ti}]",
                )
            else:
                ii = self.index(source, "images", f"textures[{ti}].source")
                tex = self.image(ii)
        out = (Material.make(str(mat.get("name") or ""), c, tex), coord)
        self._materials[mi] = out
        return out

    def image(self, ii: int) -> NDArray[np.uint8] | None:
        """``images[ii]`` decoded with Pillow to ``(H, W, 4)`` uint8 RGBA (row 0 = top), from
        its buffer view or URI (data URI or a file beside the model); ``None``, with a warning,
        when the image cannot be decoded."""
        import io

        from PIL import Image

        img = self.items("images")[ii]
        where = f"images[{ii}]"
        if "bufferView" in img:
            data, _ = self._view_bytes(img["bufferView"], f"{where}.bufferView")
            raw = bytes(data)
        elif isinstance(img.get("uri"), str):
            try:
                raw = _uri_bytes(img["uri"], self.path, f"{where}.uri")
            except ParseError as exc:  # a missing texture should not stop the animation
                self.note(f"texture not read, drawn in the base colour: {exc.reason}", where)
                return None
        else:
            raise self.error("an image needs a bufferView or a uri", where)
        try:
            with Image.open(io.BytesIO(raw)) as im:
                im.load()
                rgba = np.array(im.convert("RGBA"), dtype=np.uint8)
        except Exception as exc:  # Pillow raises many types (SyntaxError for broken PNGs)
            self.note(f"image cannot be decoded ({exc}); drawn in the base colour", where)
            return None
        return rgba


# ------------------------------------------------------------------------------ containers


def _load_document(path: str) -> tuple[dict, list[bytes]]:
    data = read_bytes(path)
    if data[:4] == b"glTF":
        return parse_glb_bytes(data, path)
    try:
        text = data.decode("utf-8-sig")
        json.loads(text)  # precise syntax errors (line numbers) before pygltflib sees it
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        line = getattr(exc, "lineno", None)
        raise ParseError(
            f"not a glTF file (invalid JSON: {getattr(exc, 'msg', exc)})", path, line
        ) from None
    doc = _through_pygltflib(lambda: pygltflib.GLTF2.from_json(text), path)
    return doc, _external_buffers(doc, path, None)


def _through_pygltflib(make, path: str | None) -> dict:
    """Parse with pygltflib and return the document as plain JSON data."""
    try:
        gltf = make()
        return json.loads(gltf.to_json())
    except ParseError:
        raise
    except Exception as exc:  # pygltflib raises many types on malformed documents
        raise ParseError(
            f"malformed glTF document: {type(exc).__name__}: {exc}", path, None, "root"
        ) from None


def parse_glb_bytes(data: bytes, path: str | None = None) -> tuple[dict, list[bytes]]:
    """The JSON document and buffers of a GLB container (header and chunk lengths checked)."""
    if len(data) < 20:
        raise ParseError(
            f"truncated GLB: {len(data)} bytes, a header needs 20", path, None, "header"
        )
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF":
        raise ParseError("not a GLB file (magic is not 'glTF')", path, None, "header")
    if version != 2:
        raise ParseError(
            f"GLB version {version}; only glTF 2.0 is supported", path, None, "header.version"
        )
    if length != len(data):
        raise ParseError(
            f"GLB header says {length} bytes but the file has {len(data)} (truncated?)",
            path,
            None,
            "header.length",
        )
    pos = 12
    chunks = []
    while pos < len(data):
        if pos + 8 > len(data):
            raise ParseError("truncated GLB chunk header", path, None, f"chunk {len(chunks)}")
        clen, ctype = struct.unpack_from("<I4s", data, pos)
        if pos + 8 + clen > len(data):
            raise ParseError(
                f"GLB chunk {len(chunks)} runs past the end of the file",
                path,
                None,
                f"chunk {len(chunks)}",
            )
        chunks.append((ctype, data[pos + 8 : pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != b"JSON":
        raise ParseError("GLB has no JSON chunk first", path, None, "chunk 0")
    try:
        json.loads(chunks[0][1].decode("utf-8").rstrip(" \x00"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParseError(
            f"GLB JSON chunk is not valid JSON: {exc}", path, None, "chunk 0"
        ) from None
    holder: dict = {}

    def load():
        g = pygltflib.GLTF2.load_from_bytes(data)
        holder["blob"] = g.binary_blob()
        return g

    doc = _through_pygltflib(load, path)
    bin_chunk = next((c for t, c in chunks[1:] if t == b"BIN\x00"), None)
    if (
        bin_chunk is not None
        and holder.get("blob") is not None
        and len(holder["blob"]) != len(bin_chunk)
    ):
        raise ParseError("GLB binary chunk could not be read whole", path, None, "chunk 1")
    return doc, _external_buffers(doc, path, bin_chunk)


def _external_buffers(doc: Any, path: str | None, bin_chunk: bytes | None) -> list[bytes]:
    if not isinstance(doc, dict):
        raise ParseError("glTF JSON must be an object", path, None, "root")
    asset = doc.get("asset")
    if not isinstance(asset, dict) or not str(asset.get("version", "")).startswith("2"):
        raise ParseError(
            "not a glTF 2.0 asset (asset.version must be 2.x)", path, None, "asset.version"
        )
    out = []
    buffers = doc.get("buffers", [])
    if not isinstance(buffers, list):
        raise ParseError("'buffers' must be an array", path, None, "buffers")
    for i, b in enumerate(buffers):
        field = f"buffers[{i}]"
        if not isinstance(b, dict):
            raise ParseError("buffer must be an object", path, None, field)
        uri = b.get("uri")
        length = b.get("byteLength")
        if uri is None:
            if i != 0 or bin_chunk is None:
                raise ParseError(
                    "buffer without uri (only the GLB binary chunk may be)", path, None, field
                )
            data = bin_chunk
        elif isinstance(uri, str):
            data = _uri_bytes(uri, path, f"{field}.uri")
        else:
            raise ParseError("buffer uri must be a string", path, None, f"{field}.uri")
        if not isinstance(length, int) or length < 0 or length > len(data):
            raise ParseError(
                f"byteLength {length!r} but the data has {len(data)} bytes",
                path,
                None,
                f"{field}.byteLength",
            )
        out.append(data[:length])
    return out


def _uri_bytes(uri: str, path: str | None, field: str) -> bytes:
    """The bytes a glTF ``uri`` names: a data URI, or a file inside the model's folder."""
    if uri.startswith("data:"):
        try:
            header, payload = uri.split(",", 1)
            if header.endswith(";base64"):
                return base64.b64decode(payload, validate=True)
            from urllib.parse import unquote_to_bytes

            return unquote_to_bytes(payload)
        except (ValueError, base64.binascii.Error):
            raise ParseError("bad data URI", path, None, field) from None
    from urllib.parse import unquote

    folder = os.path.dirname(os.path.abspath(path)) if path else os.getcwd()
    rel = unquote(uri)
    full = os.path.normpath(os.path.join(folder, rel))
    if os.path.isabs(rel) or not (full == folder or full.startswith(folder + os.sep)):
        raise ParseError(f"file {uri!r} is outside the model's folder", path, None, field)
    try:
        with open(full, "rb") as fh:
            return fh.read()
    except OSError as exc:
        raise ParseError(f"cannot read {uri!r}: {exc.strerror or exc}", path, None, field) from None


# ------------------------------------------------------------------------------ reading


def _node_trs(node: dict, r: _Reader, i: int) -> tuple[NDArray, NDArray, NDArray]:
    field = f"nodes[{i}]"
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,) or not np.all(np.isfinite(m)):
            raise r.error("matrix must be 16 finite numbers", f"{field}.matrix")
        m = m.reshape(4, 4).T  # column-major
        t = m[:3, 3].copy()
        lin = m[:3, :3]
        s = np.linalg.norm(lin, axis=0)
        if np.linalg.det(lin) < 0:
            s[0] = -s[0]
        if np.any(np.abs(s) < 1e-12):
            raise r.error("matrix has a zero scale", f"{field}.matrix")
        rot = lin / s
        q = matrix_to_quat(rot)
        return t, q, s

    def vec(key, n, default):
        v = node.get(key, default)
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise r.error(f"{key} must be {n} finite numbers", f"{field}.{key}")
        return a

    t = vec("translation", 3, [0.0, 0.0, 0.0])
    qx = vec("rotation", 4, [0.0, 0.0, 0.0, 1.0])
    if np.linalg.norm(qx) < 1e-12:
        raise r.error("rotation is a zero quaternion", f"{field}.rotation")
    q = quat_normalize(np.roll(qx, 1))
    s = vec("scale", 3, [1.0, 1.0, 1.0])
    return t, q, s


def _scene_tree(r: _Reader) -> tuple[list[int], dict[int, int]]:
    """Root nodes of the scene and the parent of every node."""
    nodes = r.items("nodes")
    parent: dict[int, int] = {}
    for i, n in enumerate(nodes):
        kids = n.get("children", [])
        if not isinstance(kids, list):
            raise r.error("children must be an array", f"nodes[{i}].children")
        for k, c in enumerate(kids):
            r.index(c, "nodes", f"nodes[{i}].children[{k}]")
            if c in parent:
                raise r.error(
                    f"node {c} has two parents ({parent[c]} and {i})", f"nodes[{i}].children[{k}]"
                )
            parent[c] = i
    scenes = r.items("scenes")
    if scenes:
        si = r.doc.get("scene", 0)
        si = r.index(si, "scenes", "scene")
        roots = scenes[si].get("nodes", [])
        for k, n in enumerate(roots):
            r.index(n, "nodes", f"scenes[{si}].nodes[{k}]")
            if n in parent:
                raise r.error(f"scene root {n} also has a parent", f"scenes[{si}].nodes[{k}]")
    else:
        roots = [i for i in range(len(nodes)) if i not in parent]
    # cycle check: walk up from every node
    for i in range(len(nodes)):
        seen = 0
        j = i
        while j in parent:
            j = parent[j]
            seen += 1
            if seen > len(nodes):
                raise r.error("the node hierarchy has a cycle", f"nodes[{i}]")
    return list(roots), parent


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for n in names:
        if n in seen:
            k = seen[n]
            while f"{n}.{k:03d}" in seen:
                k += 1
            seen[n] = k + 1
            n = f"{n}.{k:03d}"
        seen[n] = seen.get(n, 1)
        out.append(n)
    return out


def read_gltf(path: str | PathLike[str], *, name: str | None = None) -> Character:
    """Read a ``.gltf`` or ``.glb`` file into a :class:`~animkit.Character`."""
    spath = os.fspath(path)
    doc, buffers = _load_document(spath)
    r = _Reader(doc, buffers, spath)
    try:
        char = _build(r, name)
    except SkinningError as exc:
        raise ParseError(str(exc), spath) from None
    r.warn_grouped()
    return char


def _build(r: _Reader, name: str | None) -> Character:
    nodes = r.items("nodes")
    skins = r.items("skins")
    meshes = r.items("meshes")
    if not nodes:
        raise r.error("the file has no nodes", "nodes")
    roots, parent = _scene_tree(r)
    # nodes reachable from the scene, depth first
    children: dict[int, list[int]] = {}
    for c, p in parent.items():
        children.setdefault(p, []).append(c)
    for p in children:
        children[p] = [c for c in nodes[p].get("children", [])]
    order: list[int] = []
    stack = list(reversed(roots))
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children.get(n, [])))
    in_scene = set(order)
    # nodes we need: skin joints, mesh nodes, skeleton roots, and their ancestors
    needed: set[int] = set()
    for si, skin in enumerate(skins):
        joints = skin.get("joints")
        if not isinstance(joints, list) or not joints:
            raise r.error("a skin needs a non-empty joints array", f"skins[{si}].joints")
        for k, j in enumerate(joints):
            r.index(j, "nodes", f"skins[{si}].joints[{k}]")
            if j not in in_scene:
                raise r.error(
                    f"joint node {j} is not in the scene's node tree", f"skins[{si}].joints[{k}]"
                )
            needed.add(j)
    mesh_nodes = []
    for i, n in enumerate(nodes):
        if "mesh" in n and i in in_scene:
            r.index(n["mesh"], "meshes", f"nodes[{i}].mesh")
            mesh_nodes.append(i)
            if "skin" in n:
                r.index(n["skin"], "skins", f"nodes[{i}].skin")
            else:
                needed.add(i)  # a rigid mesh moves with its node: the node is part of the rig
    if not needed:
        raise r.error("no skins and no meshes in the scene: nothing to load", "nodes")
    mesh_set = set(mesh_nodes)
    closure = set()
    for n in needed:
        while True:
            closure.add(n)
            if n not in parent:
                break
            n = parent[n]
    order = [n for n in order if n in closure]
    index = {n: k for k, n in enumerate(order)}
    raw_names = [str(nodes[n].get("name") or f"node_{n}") for n in order]
    names = _unique(raw_names)
    trs = [_node_trs(nodes[n], r, n) for n in order]
    t = np.array([x[0] for x in trs])
    q = np.array([x[1] for x in trs])
    s = np.array([x[2] for x in trs])
    par = np.array([index[parent[n]] if n in parent else -1 for n in order], dtype=np.int64)
    # joint 0 must be a root; DFS from the scene roots guarantees it
    skeleton = Skeleton(
        names, par, t, rotation_orders=["XYZ"] * len(order), name=name or stem(r.path)
    )
    has_scale = not np.allclose(s, 1.0, atol=0.0, rtol=0.0)
    rest = Posture(skeleton, q, t[0], scales=s if has_scale else None)
    out_meshes: list[SkinnedMesh] = []
    for mi, mesh in enumerate(meshes):
        users = [n for n in sorted(mesh_set) if nodes[n].get("mesh") == mi]
        prims = mesh.get("primitives", [])
        if not isinstance(prims, list) or not prims:
            raise r.error("a mesh needs primitives", f"meshes[{mi}].primitives")
        for node in users:
            for pi, prim in enumerate(prims):
                label = mesh.get("name") or nodes[node].get("name") or f"mesh_{mi}"
                if len(prims) > 1:
                    label = f"{label}_{pi + 1}"
                geo, sets = _primitive(r, prim, f"meshes[{mi}].primitives[{pi}]", label)
                skin_i = nodes[node].get("skin")
                if skin_i is None or not sets:
                    if skin_i is not None:
                        r.note("skinned mesh without JOINTS/WEIGHTS: drawn rigidly", repr(label))
                    out_meshes.append(SkinnedMesh.rigid(geo, index[node]))
                    continue
                skin = skins[skin_i]
                joints = [index[j] for j in skin["joints"]]
                if "inverseBindMatrices" in skin:
                    ibm = r.floats(
                        skin["inverseBindMatrices"], f"skins[{skin_i}].inverseBindMatrices", 16
                    )
                    if len(ibm) < len(joints):
                        raise r.error(
                            f"{len(ibm)} matrices for {len(joints)} joints",
                            f"skins[{skin_i}].inverseBindMatrices",
                        )
                    ibm = ibm[: len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)
                else:  # spec: identity matrices when none are given
                    ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4))
                idx = np.concatenate([a for a, _ in sets], axis=1)
                w = np.concatenate([b for _, b in sets], axis=1)
                bad = (w > 0) & ((idx < 0) | (idx >= len(joints)))
                if np.any(bad):
                    v = int(np.argwhere(bad)[0, 0])
                    raise r.error(
                        f"vertex {v} uses joint {int(idx[v][bad[v]][0])} of a "
                        f"{len(joints)}-joint skin",
                        f"meshes[{mi}].primitives[{pi}].attributes.JOINTS_0",
                    )
                idx = np.where(w > 0, idx, 0)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    sm = SkinnedMesh.make(geo, joints, ibm, idx, w, num_joints=len(skeleton))
                for c in caught:
                    text = str(c.message)
                    name, _, rest_of = text.partition(" weights: ")
                    if rest_of:  # "mesh 'x' weights: 210 of 3273 vertices ..."
                        detail = rest_of.removesuffix("; renormalised to 1")
                        r.note("weights renormalised to sum 1", f"{name}: {detail}")
                    else:
                        r.note(text, f"mesh {label!r}")
                out_meshes.append(sm)
    motions = [
        _animation(r, ai, anim, index, skeleton, rest)
        for ai, anim in enumerate(r.items("animations"))
    ]
    return Character(
        skeleton,
        out_meshes,
        rest=rest,
        motions=[m for m in motions if m is not None],
        name=skeleton.name,
    )


def _primitive(
    r: _Reader, prim: dict, where: str, label: str
) -> tuple[Mesh, list[tuple[NDArray, NDArray]]]:
    attrs = prim.get("attributes")
    if not isinstance(attrs, dict) or "POSITION" not in attrs:
        raise r.error("primitive without POSITION", f"{where}.attributes")
    pos = r.floats(attrs["POSITION"], f"{where}.attributes.POSITION", 3)
    nv = len(pos)

    def per_vertex(key, ncomp):
        if key not in attrs:
            return None
        a = r.floats(attrs[key], f"{where}.attributes.{key}", ncomp)
        if len(a) != nv:
            raise r.error(f"{len(a)} elements for {nv} vertices", f"{where}.attributes.{key}")
        return a

    normals = per_vertex("NORMAL", 3)
    material = None
    coord = 0
    if prim.get("material") is not None:
        material, coord = r.material(prim["material"], f"{where}.material")
    uvs = per_vertex(f"TEXCOORD_{coord}", 2)
    if material is not None and material.texture is not None and uvs is None:
        r.note(f"textured material but no TEXCOORD_{coord}: drawn in the base colour", where)
        material = Material.make(material.name, material.base_color, None)
    mode = prim.get("mode", 4)
    if "indices" in prim:
        ind = r.accessor(prim["indices"], f"{where}.indices")
        if ind.shape[1] != 1 or ind.dtype.kind not in "iu":
            raise r.error("indices must be unsigned integer scalars", f"{where}.indices")
        ind = ind[:, 0].astype(np.int64)
        if ind.size and ind.max() >= nv:
            raise r.error(
                f"index {int(ind.max())} out of range for {nv} vertices", f"{where}.indices"
            )
    else:
        ind = np.arange(nv)
    if mode == 4:
        if len(ind) % 3:
            raise r.error(f"{len(ind)} indices is not a multiple of 3", f"{where}.indices")
        faces = ind.reshape(-1, 3)
    elif mode == 5:  # strip
        k = np.arange(len(ind) - 2)
        faces = np.stack([ind[k], ind[k + 1 + (k % 2)], ind[k + 2 - (k % 2)]], axis=1)
    elif mode == 6:  # fan
        k = np.arange(1, len(ind) - 1)
        faces = np.stack([np.full_like(k, ind[0]), ind[k], ind[k + 1]], axis=1)
    elif mode in (0, 1, 2, 3):
        r.note("points or lines (no faces kept)", f"{where} mode {mode}")
        faces = np.zeros((0, 3), dtype=np.int64)
    else:
        raise r.error(f"unknown primitive mode {mode!r}", f"{where}.mode")
    if prim.get("targets"):
        r.note("morph targets are not applied", where)
    sets = []
    k = 0
    while f"JOINTS_{k}" in attrs or f"WEIGHTS_{k}" in attrs:
        if f"JOINTS_{k}" not in attrs or f"WEIGHTS_{k}" not in attrs:
            raise r.error(f"JOINTS_{k} and WEIGHTS_{k} must come together", f"{where}.attributes")
        j = r.accessor(attrs[f"JOINTS_{k}"], f"{where}.attributes.JOINTS_{k}")
        if j.dtype.kind not in "iu" or j.shape[1] != 4:
            raise r.error(
                "JOINTS must be VEC4 of unsigned bytes or shorts", f"{where}.attributes.JOINTS_{k}"
            )
        w = r.floats(attrs[f"WEIGHTS_{k}"], f"{where}.attributes.WEIGHTS_{k}", 4)
        if len(j) != nv or len(w) != nv:
            raise r.error(
                "JOINTS/WEIGHTS count differs from POSITION", f"{where}.attributes.WEIGHTS_{k}"
            )
        if np.any(w < 0):
            raise r.error(
                f"negative weight at vertex {int(np.argwhere(w < 0)[0, 0])}",
                f"{where}.attributes.WEIGHTS_{k}",
            )
        sets.append((j.astype(np.int64), w))
        k += 1
    mesh = Mesh.make(label, pos, faces, normals, uvs, material)
    return mesh, sets


def _animation(
    r: _Reader, ai: int, anim: dict, index: dict[int, int], skeleton: Skeleton, rest: Posture
) -> KeyframeMotion | None:
    where = f"animations[{ai}]"
    samplers = anim.get("samplers", [])
    channels = anim.get("channels", [])
    if not isinstance(samplers, list) or not isinstance(channels, list):
        raise r.error("samplers and channels must be arrays", where)
    rot: dict[int, Track] = {}
    trans: dict[int, Track] = {}
    scale: dict[int, Track] = {}
    skipped = 0
    for ci, ch in enumerate(channels):
        cw = f"{where}.channels[{ci}]"
        if not isinstance(ch, dict):
            raise r.error("channel must be an object", cw)
        target = ch.get("target", {})
        path = target.get("path")
        node = target.get("node")
        if path == "weights":
            skipped += 1
            continue
        if path not in ("translation", "rotation", "scale"):
            raise r.error(f"unknown target path {path!r}", f"{cw}.target.path")
        if node is None:
            skipped += 1
            continue
        r.index(node, "nodes", f"{cw}.target.node")
        if node not in index:
            skipped += 1  # animates a node outside the skeleton (a camera, say)
            continue
        si = ch.get("sampler")
        if not isinstance(si, int) or not 0 <= si < len(samplers):
            raise r.error(f"sampler {si!r} out of range", f"{cw}.sampler")
        smp = samplers[si]
        sw = f"{where}.samplers[{si}]"
        times = r.floats(smp.get("input"), f"{sw}.input", 1)[:, 0]
        if times.size > 1 and np.any(np.diff(times) <= 0):
            raise r.error("key times must be strictly increasing", f"{sw}.input")
        interp = smp.get("interpolation", "LINEAR")
        dim = 4 if path == "rotation" else 3
        out = r.floats(smp.get("output"), f"{sw}.output", dim)
        kind = {"LINEAR": "linear", "STEP": "step", "CUBICSPLINE": "cubic"}.get(interp)
        if kind is None:
            raise r.error(f"unknown interpolation {interp!r}", f"{sw}.interpolation")
        n = times.size
        if kind == "cubic":
            if len(out) != 3 * n:
                raise r.error(
                    f"CUBICSPLINE needs {3 * n} output elements, got {len(out)}", f"{sw}.output"
                )
            tin, val, tout = out[0::3], out[1::3], out[2::3]
        else:
            if len(out) != n:
                raise r.error(f"{n} key times but {len(out)} output values", f"{sw}.output")
            tin = tout = None
            val = out
        if dim == 4:  # x, y, z, w -> w, x, y, z
            val = np.roll(val, 1, axis=1)
            if tin is not None:
                tin = np.roll(tin, 1, axis=1)
                tout = np.roll(tout, 1, axis=1)
            if kind != "cubic" and np.any(np.linalg.norm(val, axis=1) < 1e-12):
                raise r.error("zero quaternion key", f"{sw}.output")
        j = index[node]
        try:
            track = Track.make(
                times, val, dim, f"{cw} ({skeleton.names[j]} {path})", kind, tin, tout
            )
        except Exception as exc:
            raise r.error(str(exc), cw) from None
        {"rotation": rot, "translation": trans, "scale": scale}[path][j] = track
    if skipped:
        r.note(
            "animation channels skipped (morph weights or nodes outside the skeleton)",
            f"{where}: {skipped}",
        )
    if not (rot or trans or scale):
        return None
    root_track = trans.pop(0, None)
    return KeyframeMotion.from_tracks(
        skeleton,
        rot,
        root_track,
        translations=trans,
        scales=scale,
        base=rest,
        name=str(anim.get("name") or f"animation_{ai}"),
    )


# ------------------------------------------------------------------------------ writing


def write_gltf(
    obj: Character | Motion, path: str | PathLike[str], *, fps: float | None = None
) -> None:
    """Write a character (meshes, skin, animations) or a bare motion (a skeleton with one
    animation) as ``.glb`` (binary) or ``.gltf`` (JSON with the buffer embedded as a data URI).
    The write is atomic."""
    from ._gltf_write import build_gltf

    spath = os.fspath(path)
    data = build_gltf(obj, binary=spath.lower().endswith(".glb"), fps=fps)
    from ._atomic import atomic_write_bytes

    atomic_write_bytes(spath, data)
