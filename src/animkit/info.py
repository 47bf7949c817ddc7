"""Describing a motion: size, units and up-axis estimates, a text report (``animkit info``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kinematics import end_site_positions, forward_kinematics_arrays
from .motion import Motion

__all__ = ["BodySize", "describe_motion", "estimate_body_size"]

_AXES = "XYZ"


@dataclass(frozen=True)
class BodySize:
    """What the data say about the body's size and orientation.

    Attributes:
        height: extent along the estimated up axis, median over sampled frames (file units).
        up_axis: ``"X"``, ``"Y"`` or ``"Z"`` (``"-Y"``... when pointing down the axis).
        extents: median extent of the body along X, Y, Z.
        units: a guess at the length unit from the height of a human-sized body.
    """

    height: float
    up_axis: str
    extents: tuple[float, float, float]
    units: str


def _guess_units(h: float) -> str:
    table = [
        (1.0, 2.3, "metres (a human-sized body)"),
        (10.0, 23.0, "decimetres, or CMU/ASF units (1/0.45 inch) if about 25-30"),
        (23.0, 35.0, "CMU/ASF units (1 unit = 1/0.45 inch = 56.44 mm)"),
        (35.0, 90.0, "inches"),
        (100.0, 230.0, "centimetres"),
        (1000.0, 2300.0, "millimetres"),
    ]
    for lo, hi, name in table:
        if lo <= h <= hi:
            return name
    return "unknown (not a human-sized body in common units)"


def _upper_body(motion: Motion) -> tuple[int, list[int]]:
    """(branch joint, joints of its largest child subtree): for a human the pelvis and the
    spine with arms and head."""
    sk = motion.skeleton
    node = 0
    while len(sk.children(node)) == 1:
        node = sk.children(node)[0]
    kids = sk.children(node)
    if not kids:
        return 0, list(range(len(sk)))
    best = max(kids, key=lambda c: len(sk.descendants(c)))
    return node, [best, *sk.descendants(best)]


def estimate_body_size(motion: Motion, samples: int = 9) -> BodySize:
    """Estimate height, up axis and units from a few frames (joints and end sites).

    The up axis is the main direction from the pelvis (the first joint with several children)
    towards its largest child subtree (the upper body); the height is the body's extent along
    it, median over the sampled frames."""
    sk = motion.skeleton
    if motion.num_frames == 0:
        pos = sk.rest_positions()[None]
        pts = np.concatenate([pos, sk.rest_end_site_positions()[None]], axis=1)
    else:
        idx = np.unique(
            np.linspace(0, motion.num_frames - 1, min(samples, motion.num_frames)).round()
        )
        idx = idx.astype(np.int64)
        tr = None if motion.translations is None else motion.translations[idx]
        frames = forward_kinematics_arrays(
            sk, motion.rotations[idx], motion.root_positions[idx], tr
        )
        pos = frames.positions
        pts = np.concatenate([pos, end_site_positions(sk, frames)], axis=1)
    ext = np.median(pts.max(axis=1) - pts.min(axis=1), axis=0)
    branch, upper = _upper_body(motion)
    d = np.mean(pos[:, upper].mean(axis=1) - pos[:, branch], axis=0)
    if np.linalg.norm(d) < 1e-12:
        up = 1
        sign = 1.0
    else:
        up = int(np.argmax(np.abs(d)))
        sign = float(np.sign(d[up]))
    h = float(ext[up])
    return BodySize(
        h, ("-" if sign < 0 else "") + _AXES[up], tuple(float(x) for x in ext), _guess_units(h)
    )


@dataclass
class MotionReport:
    """Data shown by ``animkit info``."""

    path: str
    format: str
    motion: Motion
    size: BodySize
    warnings: list[str] = field(default_factory=list)

    def text(self) -> str:
        m = self.motion
        sk = m.skeleton
        lines = [
            f"file:       {self.path}",
            f"format:     {self.format}",
            f"skeleton:   {len(sk)} joints, {sk.num_end_sites} end sites, {len(sk.roots)} root(s)",
            f"frames:     {m.num_frames}",
            f"frame time: {m.frame_time:.9g} s ({m.fps:.6g} fps)",
            f"duration:   {m.duration:.6g} s",
            f"height:     {self.size.height:.4g} units along {self.size.up_axis} "
            f"(body extents X {self.size.extents[0]:.4g}, Y {self.size.extents[1]:.4g}, "
            f"Z {self.size.extents[2]:.4g})",
            f"units:      {self.size.units}",
            f"up axis:    {self.size.up_axis}"
            + (
                ""
                if self.size.up_axis == "Y"
                else f" (not Y-up: convert with --up {self.size.up_axis.lower().lstrip('-')})"
            ),
        ]
        if m.translations is not None:
            moving = [
                sk.names[j]
                for j in range(1, len(sk))
                if np.any(np.abs(m.translations[:, j] - sk.offsets[j]) > 1e-5)
            ]
            lines.append(
                f"animated translations on {len(moving)} non-root joint(s)"
                + (
                    f": {', '.join(moving[:8])}{' ...' if len(moving) > 8 else ''}"
                    if moving
                    else ""
                )
            )
        lines.append("hierarchy:")
        lines += ["  " + row for row in sk.tree().split("\n")]
        if self.warnings:
            lines.append("warnings:")
            lines += [f"  {w}" for w in self.warnings]
        else:
            lines.append("warnings:   none")
        return "\n".join(lines)


def describe_motion(
    motion: Motion, path: str, fmt: str, warnings: list[str] | None = None
) -> MotionReport:
    """A :class:`MotionReport` for ``motion`` read from ``path``."""
    return MotionReport(path, fmt, motion, estimate_body_size(motion), list(warnings or []))


def describe_character(char, path: str, fmt: str, warnings: list[str] | None = None) -> str:
    """The ``animkit info`` report of a skinned character (glTF)."""
    import numpy as np

    sk = char.skeleton
    lines = [
        f"file:       {path}",
        f"format:     {fmt}",
        f"skeleton:   {len(sk)} joints (nodes of the rig), {len(sk.roots)} root(s)",
    ]
    verts = char.skin() if char.meshes else []
    if verts:
        allv = np.concatenate(verts)
        ext = np.ptp(allv, axis=0)
        lines.append(
            f"size:       {ext[1]:.4g} units tall (extents X {ext[0]:.4g}, Y {ext[1]:.4g}, "
            f"Z {ext[2]:.4g}) in the rest pose; units: {_guess_units(float(ext.max()))}"
        )
    lines.append(f"meshes:     {len(char.meshes)}")
    for m in char.meshes:
        mesh = m.mesh
        extras = [x for x, a in (("normals", mesh.normals), ("uvs", mesh.uvs)) if a is not None]
        used = int((m.bone_weights > 0).sum(axis=1).max()) if mesh.num_vertices else 0
        rigid = " (rigid)" if len(m.joints) == 1 and m.num_influences == 1 else ""
        lines.append(
            f"  {mesh.name}: {mesh.num_vertices} vertices, {len(mesh.faces)} triangles, "
            f"{len(m.joints)} joints{rigid}, up to {used} influences per vertex"
            + (f", {' and '.join(extras)}" if extras else "")
        )
    lines.append(f"animations: {len(char.motions)}")
    for mo in char.motions:
        if hasattr(mo, "rotation_tracks"):
            tracks = [
                t
                for t in (
                    *mo.rotation_tracks,
                    mo.root_track,
                    *(mo.translation_tracks or ()),
                    *(mo.scale_tracks or ()),
                )
                if t.times.size > 1
            ]
            kinds = sorted({t.interpolation for t in tracks}) or ["constant"]
            lines.append(
                f"  {mo.name}: {mo.duration:.4g} s ({mo.start_time:.4g} to {mo.end_time:.4g}), "
                f"{mo.key_times.size} key times, {len(tracks)} animated tracks, {', '.join(kinds)}"
            )
        else:
            lines.append(f"  {mo.name}: {mo.num_frames} frames at {mo.fps:.6g} fps")
    lines.append("joints:")
    lines += ["  " + row for row in sk.tree().split("\n")]
    if warnings:
        lines.append("warnings:")
        lines += [f"  {w}" for w in warnings]
    else:
        lines.append("warnings:   none")
    return "\n".join(lines)
