"""BVH (Biovision Hierarchy) reading and writing.

Reading handles the dialects that exist: per-joint channel orders, 6 channels on any joint,
End Sites (named or not) and leaf joints without them, CRLF / LF / lone-CR line ends and mixes
of them, tabs, case-insensitive keywords, joint names with spaces and colons, ``Frame Time:
.0083333``, exponents such as ``e-007``, several ROOT hierarchies, a hierarchy that starts with
``JOINT`` instead of ``ROOT`` (a warning; read as a root, as Blender does), leaves written as
``JOINT name { OFFSET ... CHANNELS 0 }`` without an End Site, and a frame count that does not
match the rows present (a warning; the rows present are used).

Rules (the conventions of Blender's and three.js's importers):

* A channel order is the intrinsic order of composition: ``Zrotation Xrotation Yrotation`` is
  ``R = Rz @ Rx @ Ry`` (column vectors). Angles are degrees.
* Position channels, on the root or any other joint, **replace** that joint's OFFSET
  component by component (``position_mode="replace"``, the default). ``position_mode="add"``
  adds them to the OFFSET instead (what some MakeHuman exports need).

The MOTION block is parsed in bulk by numpy's C text parser, and Euler angles are turned into
quaternions by a compiled kernel; there is no Python work per value or per frame. Errors name
the file, the line and what was expected (:class:`~animkit.errors.ParseError`).

Writing keeps joint names, channel layouts and orders, end sites and the frame time. When a
motion was read from a BVH file and is unchanged, the written Euler angles are the file's own
(so read -> write -> read reproduces every channel value); otherwise each frame's angles are
the Euler triple nearest the previous frame's (:func:`continuous_euler`: both Euler branches
and 360-degree turns), so curve editors see smooth curves. Writes are atomic.
"""

from __future__ import annotations

import io
import os
import re
import warnings
from dataclasses import dataclass
from os import PathLike
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .. import _kernels
from ..editing import convert
from ..errors import AnimkitError, AnimkitWarning, ParseError
from ..motion import Motion
from ..rotations import quat_to_euler
from ..skeleton import CHANNEL_NAMES, Skeleton
from ._atomic import atomic_write_text
from ._files import read_bytes, stem

__all__ = ["BvhSource", "format_bvh", "parse_bvh", "read_bvh", "write_bvh"]

PositionMode = Literal["replace", "add"]

_CHANNEL_CANON = {c.lower(): c for c in CHANNEL_NAMES}
_MAX_JOINTS = 100_000
_DEFAULT_FRAME_TIME = 1.0 / 30.0


@dataclass(frozen=True, eq=False)
class BvhSource:
    """Provenance of a motion read from BVH: the channel values exactly as read.

    Attributes:
        path: the file, or ``None`` for text.
        channel_values: ``(F, C)`` read-only channel values in file column order (degrees for
            rotations, file units for positions).
        position_mode: the rule the file was read with.
        skeleton: the skeleton the values belong to (as read, before any scale or axis change).
    """

    path: str | None
    channel_values: NDArray[np.float64]
    position_mode: str
    skeleton: Skeleton


# ------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------


class _Tokens:
    """Header tokens with line numbers; ROOT/JOINT names take the rest of their line."""

    def __init__(self, text: str, path: str | None) -> None:
        self.path = path
        self.lines = [line.split() for line in text.split("\n")]
        self.li = 0  # line index
        self.ti = 0  # token index within the line
        self.last = 1  # line number of the last token taken
        self._skip()

    def _skip(self) -> None:
        while self.li < len(self.lines) and self.ti >= len(self.lines[self.li]):
            self.li += 1
            self.ti = 0

    @property
    def lineno(self) -> int:
        """Line of the next token (or the last line at the end)."""
        return min(self.li, len(self.lines) - 1) + 1

    def at_end(self) -> bool:
        return self.li >= len(self.lines)

    def peek(self) -> str | None:
        return None if self.at_end() else self.lines[self.li][self.ti]

    def next(self, expected: str) -> str:
        if self.at_end():
            raise self.error(f"unexpected end of the hierarchy, expected {expected}")
        tok = self.lines[self.li][self.ti]
        self.last = self.li + 1
        self.ti += 1
        self._skip()
        return tok

    def rest_of_line(self) -> list[str]:
        if self.at_end():
            return []
        rest = self.lines[self.li][self.ti :]
        self.last = self.li + 1
        self.li += 1
        self.ti = 0
        self._skip()
        return rest

    def error(self, reason: str, field: str | None = None) -> ParseError:
        """An error at the last token taken."""
        return ParseError(reason, self.path, self.last, field)


class _Node:
    __slots__ = ("channels", "end_sites", "line", "name", "offset", "parent")

    def __init__(self, name: str, parent: int, line: int) -> None:
        self.name = name
        self.parent = parent
        self.line = line
        self.offset: list[float] | None = None
        self.channels: list[str] | None = None
        self.end_sites: list[tuple[str, list[float] | None]] = []


def _number(tok: str, toks: _Tokens, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise toks.error(f"expected a number for {what}, got {tok!r}", what) from None
    if not np.isfinite(v):
        raise toks.error(f"{what} must be finite, got {tok!r}", what)
    return v


def _name_from(tokens: list[str], toks: _Tokens, keyword: str) -> tuple[str, bool]:
    """Joint name from the rest of a ROOT/JOINT line; returns (name, brace_seen)."""
    brace = False
    if tokens and tokens[-1] == "{":
        tokens = tokens[:-1]
        brace = True
    elif tokens and tokens[-1].endswith("{"):
        tokens = [*tokens[:-1], tokens[-1][:-1]]
        brace = True
    name = " ".join(tokens)
    if not name and keyword != "End Site":
        raise toks.error(f"{keyword} without a name", keyword)
    return name, brace


def _parse_hierarchy(text: str, path: str | None) -> list[_Node]:
    toks = _Tokens(text, path)
    tok = toks.next("HIERARCHY")
    if tok.upper() != "HIERARCHY":
        raise toks.error(f"expected HIERARCHY, got {tok!r}", "HIERARCHY")
    nodes: list[_Node] = []
    # stack entries: ("joint", index) or ("end", (joint index, end-site index))
    stack: list[tuple[str, int, int]] = []
    while not toks.at_end():
        line = toks.lineno
        tok = toks.next("a keyword")
        key = tok.upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and stack:
                raise toks.error("ROOT inside another joint's block", "ROOT")
            if key == "JOINT" and stack and stack[-1][0] != "joint":
                raise toks.error("JOINT inside an End Site", "JOINT")
            if key == "JOINT" and not stack:
                # a hierarchy written with JOINT for its root (a common Python BVH writer
                # does this; Blender reads it as a root)
                warnings.warn(
                    f"{path or '<text>'}, line {line}: the hierarchy starts with JOINT, not "
                    "ROOT; read as a root joint",
                    AnimkitWarning,
                    stacklevel=4,
                )
            name, brace = _name_from(toks.rest_of_line(), toks, key)
            if len(nodes) >= _MAX_JOINTS:
                raise toks.error(f"more than {_MAX_JOINTS} joints")
            parent = stack[-1][1] if stack else -1
            nodes.append(_Node(name, parent, line))
            if not brace:
                b = toks.next("'{'")
                if b != "{":
                    raise toks.error(f"expected '{{' after {key} {name}, got {b!r}", "{")
            stack.append(("joint", len(nodes) - 1, -1))
        elif key == "END":
            if not stack or stack[-1][0] != "joint":
                raise toks.error("End Site outside a joint's block", "End Site")
            rest = toks.rest_of_line()
            if not rest or rest[0].upper() not in ("SITE", "SITE{"):
                raise toks.error("expected 'Site' after 'End'", "End Site")
            if rest[0].upper() == "SITE{":
                rest = ["Site", "{", *rest[1:]]
            name, brace = _name_from(rest[1:], toks, "End Site")
            j = stack[-1][1]
            nodes[j].end_sites.append((name, None))
            if not brace:
                b = toks.next("'{'")
                if b != "{":
                    raise toks.error(f"expected '{{' after End Site, got {b!r}", "{")
            stack.append(("end", j, len(nodes[j].end_sites) - 1))
        elif key == "OFFSET":
            if not stack:
                raise toks.error("OFFSET outside a joint's block", "OFFSET")
            vals = [_number(toks.next("an OFFSET value"), toks, "OFFSET") for _ in range(3)]
            kind, j, e = stack[-1]
            if kind == "joint":
                if nodes[j].offset is not None:
                    raise toks.error(f"second OFFSET for joint {nodes[j].name!r}", "OFFSET")
                nodes[j].offset = vals
            else:
                es_name, es_off = nodes[j].end_sites[e]
                if es_off is not None:
                    raise toks.error("second OFFSET in an End Site", "OFFSET")
                nodes[j].end_sites[e] = (es_name, vals)
        elif key == "CHANNELS":
            if not stack or stack[-1][0] != "joint":
                raise toks.error("CHANNELS outside a joint's block", "CHANNELS")
            j = stack[-1][1]
            if nodes[j].channels is not None:
                raise toks.error(f"second CHANNELS for joint {nodes[j].name!r}", "CHANNELS")
            ntok = toks.next("a channel count")
            try:
                n = int(ntok)
            except ValueError:
                raise toks.error(f"expected a channel count, got {ntok!r}", "CHANNELS") from None
            if not 0 <= n <= 6:
                raise toks.error(f"channel count must be 0..6, got {n}", "CHANNELS")
            chans = []
            for _ in range(n):
                c = toks.next("a channel name")
                canon = _CHANNEL_CANON.get(c.lower())
                if canon is None:
                    raise toks.error(
                        f"unknown channel {c!r}; expected one of {', '.join(CHANNEL_NAMES)}",
                        "CHANNELS",
                    )
                if canon in chans:
                    raise toks.error(f"channel {canon} listed twice", "CHANNELS")
                chans.append(canon)
            nodes[j].channels = chans
        elif key == "}":
            if not stack:
                raise toks.error("unbalanced '}'", "}")
            kind, j, e = stack.pop()
            if kind == "joint" and nodes[j].offset is None:
                raise ParseError(
                    f"joint {nodes[j].name!r} has no OFFSET", path, nodes[j].line, "OFFSET"
                )
            if kind == "end" and nodes[j].end_sites[e][1] is None:
                raise toks.error("End Site without an OFFSET", "OFFSET")
        elif key == "MOTION":
            raise toks.error("MOTION inside the hierarchy (missing '}')", "MOTION")
        else:
            expected = "ROOT or MOTION" if not stack else "JOINT, End Site, OFFSET, CHANNELS or '}'"
            raise toks.error(f"unexpected {tok!r}, expected {expected}")
    if stack:
        raise toks.error(f"unexpected end of the hierarchy: {len(stack)} block(s) not closed", "}")
    if not nodes:
        raise ParseError("no ROOT joint in the hierarchy", path, toks.lineno, "ROOT")
    return nodes


def _unique_names(nodes: list[_Node], path: str | None) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    renamed = []
    for node in nodes:
        name = node.name
        if name in seen:
            k = seen[name]
            new = f"{name}.{k:03d}"
            while new in seen:
                k += 1
                new = f"{name}.{k:03d}"
            renamed.append(f"line {node.line}: {name!r} -> {new!r}")
            seen[name] = k + 1
            name = new
        seen[name] = seen.get(name, 1)
        out.append(name)
    if renamed:  # one warning for all of them
        count = (
            f"{len(renamed)} duplicate joint names renamed"
            if len(renamed) > 1
            else ("duplicate joint name renamed")
        )
        shown = "; ".join(renamed[:3]) + (
            f" and {len(renamed) - 3} more" if len(renamed) > 3 else ""
        )
        warnings.warn(f"{path or '<text>'}: {count} ({shown})", AnimkitWarning, stacklevel=4)
    return out


_NONBLANK = re.compile(rb"\S")
_MOTION_RE = re.compile(rb"^[ \t]*MOTION[ \t]*$", re.M | re.I)
_FRAMES_RE = re.compile(rb"[ \t\n]*Frames[ \t]*:?[ \t]*([^\s]*)[ \t]*(?:\n|\Z)", re.I)
_FTIME_RE = re.compile(rb"[ \t\n]*Frame[ \t]*Time[ \t]*:?[ \t]*([^\s]*)[ \t]*(?:\n|\Z)", re.I)


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def parse_bvh(
    data: bytes | str,
    path: str | PathLike[str] | None = None,
    *,
    position_mode: PositionMode = "replace",
    name: str | None = None,
) -> Motion:
    """Parse BVH text (``bytes`` or ``str``) into a :class:`~animkit.Motion`.

    Args:
        data: the file's contents.
        path: used in error messages and as the default name.
        position_mode: ``"replace"`` (position channels replace the OFFSET) or ``"add"``.
        name: the motion's name (default: the file stem).
    """
    spath = None if path is None else os.fspath(path)
    if position_mode not in ("replace", "add"):
        raise ValueError(f"position_mode must be 'replace' or 'add', got {position_mode!r}")
    if isinstance(data, str):
        data = data.encode("utf-8")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    nul = data.find(b"\x00")
    if nul >= 0:
        line = (
            data.count(b"\n", 0, nul) + data.count(b"\r", 0, nul) - data.count(b"\r\n", 0, nul) + 1
        )
        raise ParseError("binary data (NUL byte): not a BVH text file", spath, line)
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if _NONBLANK.search(data) is None:
        raise ParseError("empty file", spath, 1, "HIERARCHY")

    m = _MOTION_RE.search(data)
    if m is None:
        # Still parse the hierarchy first so its errors are reported precisely.
        _parse_hierarchy(_decode(data), spath)
        raise ParseError(
            "no MOTION section after the hierarchy", spath, data.count(b"\n") + 1, "MOTION"
        )
    header = data[: m.start()]
    nodes = _parse_hierarchy(_decode(header), spath)
    n_header_lines = header.count(b"\n")

    def line_of(offset: int) -> int:  # 1-based line of a byte offset after the hierarchy
        return n_header_lines + data.count(b"\n", m.start(), offset) + 1

    pos = m.end()
    fm = _FRAMES_RE.match(data, pos)
    if fm is None or not data[pos : fm.end()].strip().lower().startswith(b"frames"):
        raise ParseError("expected 'Frames: <count>'", spath, line_of(pos) + 1, "Frames")
    try:
        n_header = int(fm.group(1))
        if n_header < 0:
            raise ValueError
    except ValueError:
        raise ParseError(
            f"frame count must be a non-negative integer, got {fm.group(1).decode('latin-1')!r}",
            spath,
            line_of(fm.start(1)),
            "Frames",
        ) from None
    pos = fm.end()
    tm = _FTIME_RE.match(data, pos)
    if tm is None or not data[pos : tm.end()].strip().lower().startswith(b"frame"):
        raise ParseError("expected 'Frame Time: <seconds>'", spath, line_of(pos), "Frame Time")
    line = line_of(tm.start(1))
    try:
        frame_time = float(tm.group(1))
    except ValueError:
        raise ParseError(
            f"frame time must be a number of seconds, got {tm.group(1).decode('latin-1')!r}",
            spath,
            line,
            "Frame Time",
        ) from None
    if not np.isfinite(frame_time) or frame_time < 0:
        raise ParseError(
            f"frame time must be a positive number of seconds, got {frame_time}",
            spath,
            line,
            "Frame Time",
        )
    if frame_time == 0:
        warnings.warn(
            f"{spath or '<text>'}, line {line}: frame time is 0; using {_DEFAULT_FRAME_TIME:.6g} s",
            AnimkitWarning,
            stacklevel=2,
        )
        frame_time = _DEFAULT_FRAME_TIME
    first_data_line = line_of(tm.end())
    body_start = tm.end()

    names = _unique_names(nodes, spath)
    channels = [tuple(nd.channels or ()) for nd in nodes]
    n_channels = sum(len(c) for c in channels)
    values = _parse_values(data, body_start, n_channels, n_header, spath, first_data_line)

    skeleton = Skeleton(
        names,
        np.array([nd.parent for nd in nodes], dtype=np.int64),
        np.array([nd.offset for nd in nodes], dtype=np.float64),
        channels=channels,
        end_sites=[
            (es_name, j, es_off) for j, nd in enumerate(nodes) for es_name, es_off in nd.end_sites
        ],
        name=name if name is not None else stem(spath),
    )
    values.setflags(write=False)
    rot, root, trans = channels_to_arrays(skeleton, values, position_mode)
    # The arrays are new and checked (finite values, unit quaternions by construction).
    return Motion._from_owned(
        skeleton,
        rot,
        root,
        frame_time,
        translations=trans,
        name=skeleton.name,
        source=BvhSource(spath, values, position_mode, skeleton),
    )


def _parse_values(
    data: bytes, start: int, n_channels: int, n_header: int, path: str | None, line0: int
) -> NDArray:
    """(F, C) channel values from ``data[start:]``, the text after 'Frame Time'. The bulk
    parse reads straight from ``data`` (no copy of the motion block)."""
    blank = _NONBLANK.search(data, start) is None
    if n_channels == 0:
        if not blank:
            raise ParseError("motion data present but no joint has channels", path, line0)
        return np.zeros((n_header, 0))
    body = None
    if blank:
        values = np.zeros((0, n_channels))
    else:
        stream = io.BytesIO(data)  # shares the bytes object's buffer
        stream.seek(start)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                values = np.loadtxt(stream, dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            body = data[start:]
            values = _diagnose_values(body, n_channels, path, line0)
    if values.shape[1] != n_channels:
        # consistent rows of the wrong width: report the first line
        first = _nonblank_lines(data[start:] if body is None else body, limit=1)[0]
        raise ParseError(
            f"expected {n_channels} channel values per frame, got {values.shape[1]}",
            path,
            line0 + first[0],
            "MOTION",
        )
    if not np.all(np.isfinite(values)):
        r, c = (int(i) for i in np.argwhere(~np.isfinite(values))[0])
        ln = _nonblank_lines(data[start:] if body is None else body, limit=r + 1)[r][0]
        raise ParseError(
            f"non-finite channel value ({values[r, c]}) in column {c + 1}",
            path,
            line0 + ln,
            "MOTION",
        )
    if values.shape[0] != n_header:
        warnings.warn(
            f"{path or '<text>'}: header says {n_header} frames but {values.shape[0]} rows are "
            "present; using the rows present",
            AnimkitWarning,
            stacklevel=3,
        )
    return values


def _nonblank_lines(body: bytes, limit: int | None = None) -> list[tuple[int, bytes]]:
    """(0-based line offset, line) of the first ``limit`` non-blank lines."""
    out = []
    for i, ln in enumerate(body.split(b"\n")):
        if ln.strip():
            out.append((i, ln))
            if limit is not None and len(out) >= limit:
                break
    return out


def _diagnose_values(body: bytes, n_channels: int, path: str | None, line0: int) -> NDArray:
    """Slow path when the bulk parse fails: find the first bad line and say what is wrong.
    A short last row (a truncated file) is dropped with a warning."""
    rows = _nonblank_lines(body)
    good: list[list[float]] = []
    for k, (i, ln) in enumerate(rows):
        toks = ln.split()
        vals = []
        for t in toks:
            try:
                vals.append(float(t))
            except ValueError:
                raise ParseError(
                    f"not a number: {t.decode('latin-1')[:40]!r} (expected {n_channels} channel "
                    "values per frame)",
                    path,
                    line0 + i,
                    "MOTION",
                ) from None
        if len(vals) != n_channels:
            if k == len(rows) - 1 and len(vals) < n_channels:
                warnings.warn(
                    f"{path or '<text>'}, line {line0 + i}: last frame has {len(vals)} of "
                    f"{n_channels} values (truncated file?); it is dropped",
                    AnimkitWarning,
                    stacklevel=4,
                )
                break
            raise ParseError(
                f"expected {n_channels} channel values, got {len(vals)}",
                path,
                line0 + i,
                "MOTION",
            )
        good.append(vals)
    return np.array(good, dtype=np.float64).reshape(len(good), n_channels)


def channel_layout(skeleton: Skeleton) -> tuple[NDArray, NDArray, NDArray]:
    """Column indices of a channel-based skeleton's channels.

    Returns:
        rot_idx: ``(J, 3)`` column of each rotation channel in file order (``-1`` padding),
        rot_axis: ``(J, 3)`` axis (0=X, 1=Y, 2=Z) of each,
        pos_idx: ``(J, 3)`` column of the X, Y, Z position channels (``-1`` where absent).
    """
    j = len(skeleton)
    rot_idx = np.full((j, 3), -1, dtype=np.int64)
    rot_axis = np.zeros((j, 3), dtype=np.int64)
    pos_idx = np.full((j, 3), -1, dtype=np.int64)
    col = 0
    for i, joint in enumerate(skeleton.joints):
        k = 0
        for c in joint.channels:
            axis = "XYZ".index(c[0])
            if c.endswith("rotation"):
                rot_idx[i, k] = col
                rot_axis[i, k] = axis
                k += 1
            else:
                pos_idx[i, axis] = col
            col += 1
    return rot_idx, rot_axis, pos_idx


def channels_to_arrays(
    skeleton: Skeleton, values: NDArray, position_mode: PositionMode = "replace"
) -> tuple[NDArray, NDArray, NDArray | None]:
    """Motion arrays from BVH channel values ``(F, C)``:
    ``rotations (F, J, 4), root_positions (F, 3), translations (F, J, 3) or None``."""
    rot_idx, rot_axis, pos_idx = channel_layout(skeleton)
    values = np.ascontiguousarray(values, dtype=np.float64)
    rot = _kernels.euler_channels_to_quat(values, rot_idx, rot_axis)
    f = values.shape[0]
    offsets = skeleton.offsets

    def translation(j: int) -> NDArray:
        t = np.broadcast_to(offsets[j], (f, 3)).copy()
        for a in range(3):
            c = pos_idx[j, a]
            if c >= 0:
                t[:, a] = (
                    values[:, c] if position_mode == "replace" else offsets[j, a] + values[:, c]
                )
        return t

    root = translation(0)
    trans = None
    animated = [j for j in range(1, len(skeleton)) if np.any(pos_idx[j] >= 0)]
    if animated:
        trans = np.broadcast_to(offsets, (f, len(skeleton), 3)).copy()
        for j in animated:
            trans[:, j] = translation(j)
    return rot, root, trans


def read_bvh(
    path: str | PathLike[str],
    *,
    position_mode: PositionMode = "replace",
    scale: float | None = None,
    up: str | None = None,
    name: str | None = None,
) -> Motion:
    """Read a BVH file.

    Args:
        path: the file.
        position_mode: ``"replace"`` (default) or ``"add"``; see the module docstring.
        scale: multiply every length (e.g. ``0.01`` for centimetres to metres).
        up: the file's up axis (``"y"``, ``"z"`` or ``"x"``); it is turned into animkit's +Y.
        name: the motion's name (default: the file stem).
    """
    spath = os.fspath(path)
    motion = parse_bvh(read_bytes(spath), spath, position_mode=position_mode, name=name)
    return convert(motion, scale=scale, up=up)


# ------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    """Shortest text that reads back as exactly ``x``."""
    r = repr(float(x))
    if r == "-0.0":
        r = "0.0"
    return r


def _layout_for_writing(motion: Motion, rotation_order: str | None) -> list[tuple[str, ...]]:
    sk = motion.skeleton
    animated = np.zeros(len(sk), dtype=bool)
    if motion.translations is not None:
        animated = np.any(np.abs(motion.translations - sk.offsets) > 1e-9, axis=(0, 2))
    out = []
    for j, joint in enumerate(sk.joints):
        order = (rotation_order or joint.rotation_order).upper()
        rot = tuple(f"{a}rotation" for a in order)
        if joint.channels and rotation_order is None:
            ch = list(joint.channels)
            if len(joint.rotation_channels) not in (0, 3):
                # fewer than 3 rotation channels: keep them only if the motion fits them
                if not _fits_axes(motion.rotations[:, j], joint.rotation_channels):
                    ch = [c for c in ch if c.endswith("position")] + list(rot)
            elif not joint.rotation_channels and not np.allclose(
                np.abs(motion.rotations[:, j, 0]), 1.0, atol=1e-12
            ):
                ch = ch + list(rot)
        else:
            pos = tuple(c for c in joint.channels if c.endswith("position"))
            if joint.is_root and not pos:
                pos = ("Xposition", "Yposition", "Zposition")
            ch = list(pos) + list(rot)
        if animated[j] and not any(c.endswith("position") for c in ch):
            ch = ["Xposition", "Yposition", "Zposition", *ch]
        out.append(tuple(ch))
    return out


def _fits_axes(q: NDArray, rot_channels: tuple[str, ...]) -> bool:
    axes = "".join(c[0] for c in rot_channels)
    order = axes + "".join(a for a in "XYZ" if a not in axes)
    ang = quat_to_euler(q, order)
    return bool(np.all(np.abs(ang[..., len(axes) :]) < 1e-9))


def _wrap_pi(a: NDArray) -> NDArray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def continuous_euler(q: NDArray, order: str, switch_branches: bool = True) -> NDArray:
    """``(F, 3)`` Euler angles in degrees of ``(F, 4)`` quaternions over time, each frame's
    triple the one nearest the previous frame's.

    Every rotation has two Euler triples, ``(a, b, c)`` and ``(a + 180, 180 - b, c + 180)``
    (Tait-Bryan), each up to 360-degree turns. The canonical decomposition keeps ``b`` within
    +-90 degrees, so a joint whose middle angle sweeps past 90 degrees jumps by 180 in the
    other two; ``np.unwrap`` cannot see that. Here the branch switches where the other
    triple is nearer the previous frame (both branches move by the same amounts, so the choice
    is made for all frames at once), then the 360-degree turns are unwrapped.
    ``switch_branches=False`` keeps the canonical branch (joints with fewer than 3 rotation
    channels, whose missing angles must stay 0).
    """
    from ..rotations import euler_equivalent

    a = quat_to_euler(q, order)
    # Gimbal lock (middle angle at +-90 degrees, or 0/180 for proper Euler orders): only the
    # sum or difference of the outer angles is defined and the canonical split puts it all in
    # one of them. Take the split nearest the previous frame's instead.
    mid = a[:, 1] if order[0] != order[2] else a[:, 1] - 0.5 * np.pi
    locked = np.flatnonzero(np.abs(np.abs(mid) - 0.5 * np.pi) < 1e-6)
    for f in locked[locked > 0]:
        a[f] = quat_to_euler(q[f], order, near=a[f - 1])
    if switch_branches and len(a) > 1:
        b = euler_equivalent(a, order)
        same = np.sum(_wrap_pi(a[1:] - a[:-1]) ** 2, axis=-1)
        cross = np.sum(_wrap_pi(a[1:] - b[:-1]) ** 2, axis=-1)
        branch = np.concatenate([[0], np.cumsum(cross < same)]) % 2 == 1
        a = np.where(branch[:, None], b, a)
    return np.rad2deg(np.unwrap(a, axis=0))


def motion_to_channels(
    motion: Motion,
    layout: list[tuple[str, ...]] | None = None,
    position_mode: PositionMode | None = None,
) -> tuple[list[tuple[str, ...]], NDArray]:
    """BVH channel layout and ``(F, C)`` values for a motion (degrees, skeleton units)."""
    sk = motion.skeleton
    src = motion.source if isinstance(motion.source, BvhSource) else None
    if layout is None:
        layout = _layout_for_writing(motion, None)
    if position_mode is None:
        position_mode = src.position_mode if src is not None else "replace"
    same_layout = (
        src is not None
        and src.skeleton is sk
        and src.channel_values.shape[0] == motion.num_frames
        and [tuple(j.channels) for j in sk.joints] == list(layout)
    )
    n_cols = sum(len(c) for c in layout)
    f = motion.num_frames
    values = np.zeros((f, n_cols))
    local = motion.local_translations()
    col = 0
    for j, chans in enumerate(layout):
        rot_ch = [c for c in chans if c.endswith("rotation")]
        rot_cols = [col + k for k, c in enumerate(chans) if c.endswith("rotation")]
        if rot_ch:
            axes = "".join(c[0] for c in rot_ch)
            order = axes + "".join(a for a in "XYZ" if a not in axes)
            if same_layout:
                near = np.zeros((f, 3))
                near[:, : len(axes)] = src.channel_values[:, rot_cols]
                ang = quat_to_euler(motion.rotations[:, j], order, degrees=True, near=near)
            else:
                ang = continuous_euler(motion.rotations[:, j], order, len(axes) == 3)
            values[:, rot_cols] = ang[:, : len(axes)]
        for k, c in enumerate(chans):
            if c.endswith("position"):
                a = "XYZ".index(c[0])
                v = local[:, j, a]
                if position_mode == "add":
                    v = v - sk.offsets[j, a]
                values[:, col + k] = v
        col += len(chans)
    return layout, values


def _format_rows(values: NDArray, precision: int) -> str:
    """The MOTION rows, each column to ``precision`` significant digits of its largest
    magnitude (fixed decimals per column, at most 12), by a compiled formatter with no Python
    work per value. Huge magnitudes, which it does not handle, fall back to ``%g``."""
    if not 1 <= precision <= 15:
        raise ValueError(f"precision must be 1..15 significant digits, got {precision}")
    values = np.ascontiguousarray(values, dtype=np.float64)
    peak = np.abs(values).max(axis=0, initial=0.0)
    if peak.max(initial=0.0) < 1e9:
        with np.errstate(divide="ignore"):
            exponent = np.floor(np.log10(np.where(peak > 0, peak, 1.0)))
        decimals = np.clip(precision - 1 - exponent, 0, 12).astype(np.int64)
        buf = np.empty(values.size * 32 + 1, dtype=np.uint8)
        n = _kernels.format_fixed(values, decimals, buf)
        return buf[:n].tobytes().decode("ascii")
    row = " ".join([f"%.{precision}g"] * values.shape[1]) + "\n"
    return "".join(row % tuple(r) for r in np.where(values == 0, 0.0, values).tolist())


def _without_scales(motion: Motion) -> Motion:
    return Motion(
        motion.skeleton,
        motion.rotations,
        motion.root_positions,
        motion.frame_time,
        translations=motion.translations,
        name=motion.name,
    )


_SCALE_HINT = (
    "BVH has no scale channels; write with drop_scales=True (animkit convert --drop-scales) "
    "to leave them out"
)


def bake_constant_scales(motion: Motion) -> Motion:
    """The motion without joint scales, with scales that are constant over the frames baked
    into the offsets, end-site offsets and translations (each joint's offset times the product
    of its ancestors' scales, per axis). The result has the same world joint and end-site
    positions (checked; 1e-6 of the body's size).

    Raises:
        AnimkitError: the scales vary over time, or are non-uniform where rotations below them
            would need a shear (not expressible as offsets); the message names
            ``drop_scales`` / ``--drop-scales``.
    """
    sc = motion.scales
    if sc is None:
        return motion
    sk = motion.skeleton
    spread = np.abs(sc - sc[:1]).max(axis=(0, 2)) if len(sc) else np.zeros(len(sk))
    if np.any(spread > 1e-6 * np.maximum(1.0, np.abs(sc).max(axis=(0, 2)))):
        j = int(np.argmax(spread))
        raise AnimkitError(
            f"joint scales vary over time (joint {sk.names[j]!r}: from "
            f"{sc[:, j].min():.4g} to {sc[:, j].max():.4g}); {_SCALE_HINT}"
        )
    s = sc[0] if len(sc) else np.ones((len(sk), 3))
    cum = np.ones((len(sk), 3))
    above = np.ones((len(sk), 3))  # product of the ancestors' scales
    for j in range(len(sk)):
        p = int(sk.parents[j])
        if p >= 0:
            above[j] = cum[p]
        cum[j] = above[j] * s[j]
    offsets = sk.offsets * above
    end_sites = [
        (n, int(p), o * cum[p])
        for n, p, o in zip(sk.end_site_names, sk.end_site_parents, sk.end_site_offsets, strict=True)
    ]
    new_sk = sk._rebuild(offsets=offsets, end_sites=end_sites)
    tr = None
    if motion.translations is not None:
        tr = np.array(motion.translations) * above[None]
    baked = Motion(
        new_sk,
        motion.rotations,
        motion.root_positions,
        motion.frame_time,
        translations=tr,
        name=motion.name,
    )
    if motion.num_frames:
        want = np.concatenate([motion.joint_positions(), motion.end_site_positions()], axis=1)
        got = np.concatenate([baked.joint_positions(), baked.end_site_positions()], axis=1)
        size = max(1e-12, float(np.ptp(want.reshape(-1, 3), axis=0).max()))
        err = float(np.abs(got - want).max())
        if err > 1e-6 * size:
            raise AnimkitError(
                "non-uniform joint scales with rotations below them cannot be baked into "
                f"offsets (joints would move by up to {err:.3g}); {_SCALE_HINT}"
            )
    return baked


def format_bvh(
    motion: Motion,
    *,
    rotation_order: str | None = None,
    position_mode: PositionMode | None = None,
    precision: int = 10,
    drop_scales: bool = False,
) -> str:
    """BVH text for a motion.

    Args:
        motion: the motion; its skeleton's channel layout is kept where it has one.
        rotation_order: write every joint's rotation in this intrinsic order (e.g. ``"ZXY"``)
            instead of its own.
        position_mode: the rule for position channel values (default: the one the motion was
            read with, else ``"replace"``).
        precision: significant digits of each channel column, relative to its largest
            value (fixed decimals per column, at most 12; trailing zeros are dropped).
        drop_scales: write a motion with joint scales (glTF) as if it had none. By default
            scales that are constant over the frames are baked into the offsets
            (:func:`bake_constant_scales`) and scales that vary raise an error, as BVH has no
            scale channels.

    Raises:
        AnimkitError: the motion's joint scales vary over time (or cannot be baked exactly);
            the message names ``drop_scales`` and ``animkit convert --drop-scales``.
    """
    if rotation_order is not None:
        from ..rotations import check_order

        check_order(rotation_order)
        if rotation_order.upper()[0] == rotation_order.upper()[2]:
            raise ValueError("BVH needs a Tait-Bryan rotation order such as 'ZXY'")
    if motion.scales is not None:
        if drop_scales:
            motion = _without_scales(motion)
        elif np.allclose(motion.scales, 1.0, atol=1e-4, rtol=0):
            motion = _without_scales(motion)
        else:
            motion = bake_constant_scales(motion)
    sk = motion.skeleton
    layout = _layout_for_writing(motion, rotation_order)
    layout, values = motion_to_channels(motion, layout, position_mode)
    out = ["HIERARCHY"]
    depth = np.zeros(len(sk), dtype=int)
    open_blocks: list[int] = []

    def close_to(parent: int) -> None:
        while open_blocks and open_blocks[-1] != parent:
            j = open_blocks.pop()
            for es in sk.segments[j].end_sites:
                ind = "\t" * (depth[j] + 1)
                out.append(f"{ind}End Site{(' ' + es.name) if es.name else ''}")
                out.append(f"{ind}{{")
                out.append(f"{ind}\tOFFSET {' '.join(_fmt(v) for v in es.offset)}")
                out.append(f"{ind}}}")
            out.append("\t" * depth[j] + "}")

    for j, joint in enumerate(sk.joints):
        p = int(sk.parents[j])
        close_to(p)
        depth[j] = depth[p] + 1 if p >= 0 else 0
        ind = "\t" * depth[j]
        out.append(f"{ind}{'ROOT' if p < 0 else 'JOINT'} {joint.name}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {' '.join(_fmt(v) for v in sk.offsets[j])}")
        ch = layout[j]
        out.append(f"{ind}\tCHANNELS {len(ch)}{(' ' + ' '.join(ch)) if ch else ''}")
        open_blocks.append(j)
    close_to(-2)
    out.append("MOTION")
    out.append(f"Frames: {motion.num_frames}")
    out.append(f"Frame Time: {_fmt(motion.frame_time)}")
    text = "\n".join(out) + "\n"
    if values.shape[1] and values.shape[0]:
        text += _format_rows(values, int(precision))
    return text


def write_bvh(
    motion: Motion,
    path: str | PathLike[str],
    *,
    rotation_order: str | None = None,
    position_mode: PositionMode | None = None,
    precision: int = 10,
    drop_scales: bool = False,
) -> None:
    """Write ``motion`` to ``path`` as BVH (atomically); see :func:`format_bvh` (constant
    joint scales are baked into the offsets; ``drop_scales=True`` writes varying ones as if
    there were none)."""
    if not isinstance(motion, Motion):
        raise TypeError(f"write_bvh needs a Motion, got {type(motion).__name__}")
    text = format_bvh(
        motion,
        rotation_order=rotation_order,
        position_mode=position_mode,
        precision=precision,
        drop_scales=drop_scales,
    )
    atomic_write_text(path, text)


# Re-exported for users who build channel data by hand.
__all__ += [
    "bake_constant_scales",
    "channel_layout",
    "channels_to_arrays",
    "continuous_euler",
    "motion_to_channels",
]
