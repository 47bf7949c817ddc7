"""Helpers shared by the four interpolation apps (posture, keyframe, motion and
multiple-motion interpolation): where their motions come from, placing a posture on the
ground, and colours. No module state: everything is computed from the viewer and its entries.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ...motion import Motion, Posture
from ...rotations import quat_apply, quat_mul
from ...trajectory import facing_angles, forward_axis, root_trajectory, yaw_quaternions
from ..library import Entry
from ..library import still_motion as still

ORANGE = (226, 132, 86)  # the viewer's character colour (framework.BODY_RGB)
BLUE = (64, 112, 214)
GREEN = (84, 168, 92)
PURPLE = (156, 96, 190)
PALE = (228, 228, 222)
PALETTE = (ORANGE, BLUE, GREEN, PURPLE, (214, 180, 60), (60, 170, 180))


def mix(colours: Sequence[Sequence[int]], weights: Sequence[float]) -> tuple[int, int, int]:
    """The weighted mean of uint8 sRGB colours (weights normalised)."""
    w = np.asarray(weights, dtype=float)
    w = w / w.sum() if w.sum() > 0 else np.full(len(w), 1.0 / len(w))
    c = w @ np.asarray(colours, dtype=float)
    return tuple(int(x) for x in np.rint(c))


def cached_entry(cache: dict, key: tuple, base: Entry, motion: Motion, role: str) -> Entry:
    """The app's derived entry for ``key`` (made once by :func:`derived`, so its mesh nodes
    are reused), now holding ``motion``."""
    e = cache.get(key)
    if e is None:
        e = cache[key] = derived(base, motion, role)
    else:
        e.motions = [motion]
    return e


def derived(base: Entry, motion: Motion, name: str) -> Entry:
    """An entry that draws ``motion`` with ``base``'s character and display scale (not in
    the library: its meshes are its own, so an app may colour them)."""
    return Entry(name, [motion], base.character, height=base.height)


def builtin_sources(viewer) -> tuple[Entry, dict[str, Motion]]:
    """The built-in character's entry and its motions sampled at 30 fps (walk, run, idle,
    wave, jump: keyframed clips)."""
    from ...data import load_default

    data = load_default()
    return viewer.builtin_character(), {n: data.motion(n, 30.0) for n in data.motions}


def travels(entry: Entry, motion: Motion) -> bool:
    """Whether a motion is locomotion: its body moves at least 0.2 body heights per second
    (a walk or a run, not a wave in place)."""
    from ...blending import measure_parameters

    return float(measure_parameters(motion)[0]) > 0.2 * entry.height


def same_skeleton_group(
    entries: Sequence[Entry], count: int, most: int | None = None, keep=None
) -> list[tuple[Entry, Motion]]:
    """(entry, motion) pairs of the loaded entries that share one skeleton (by joint names):
    the first group of at least ``count``, at most ``most`` (default ``count``) of them; ``[]``
    when no skeleton has that many. ``keep(entry, motion)``: which motions may take part."""
    groups: dict[tuple[str, ...], list[tuple[Entry, Motion]]] = {}
    for e in entries:
        for m in e.motions:
            if m.num_frames >= 10 and (keep is None or keep(e, m)):
                groups.setdefault(tuple(m.skeleton.names), []).append((e, m))
    for g in groups.values():
        if len(g) >= count:
            return g[: count if most is None else most]
    return []


def head(motion: Motion, frames: int) -> Motion:
    """The first ``frames`` frames of a motion (all of it when shorter)."""
    if motion.num_frames <= frames:
        return motion
    tr = None if motion.translations is None else motion.translations[:frames]
    sc = None if motion.scales is None else motion.scales[:frames]
    return Motion(
        motion.skeleton,
        motion.rotations[:frames],
        motion.root_positions[:frames],
        motion.frame_time,
        translations=tr,
        scales=sc,
        name=motion.name,
    )


def ground_of(posture: Posture, forward: NDArray) -> tuple[NDArray, float]:
    """The posture's ground frame: the body's position on the ground ``(3,)`` (up = 0, file
    units) and its heading (radians about +Y, 0 faces +Z)."""
    m = still(posture)
    return root_trajectory(m)[0], float(facing_angles(m, forward)[0])


def moved(posture: Posture, yaw: float, shift: NDArray) -> Posture:
    """The posture turned by ``yaw`` radians about +Y (about the origin), then moved by
    ``shift`` (file units): a rigid move of the whole body."""
    q = yaw_quaternions(yaw)
    rot = np.array(posture.rotations)
    rot[0] = quat_mul(q, rot[0])
    root = quat_apply(q, posture.root_position) + np.asarray(shift, dtype=float)
    return Posture(posture.skeleton, rot, root, posture.translations, posture.scales)


def to_ground(posture: Posture, forward: NDArray, frame: tuple[NDArray, float] | None = None):
    """The posture expressed in a ground frame (default its own): that frame's point at the
    origin, its heading along +Z."""
    g, a = ground_of(posture, forward) if frame is None else frame
    q = yaw_quaternions(-a)
    return moved(posture, -a, -quat_apply(q, g))


def facing_forward(motion: Motion) -> NDArray:
    """The motion's body-frame forward axis (:func:`animkit.trajectory.forward_axis`)."""
    return forward_axis(motion)


def cycle_key_times(motions: Sequence[Motion]) -> tuple[list[NDArray], str]:
    """Key times to align the motions in time, and how they were found: their heel strikes
    (:func:`animkit.blending.gait_key_times`; an odd count, so the first and last key are
    strikes of the same foot and the blend loops on the same step), else each clip's own
    cycle, start to end (the built-in walk and run are cycles that start at the same phase)."""
    from ...blending import gait_key_times
    from ...errors import MotionError

    try:
        keys = gait_key_times(list(motions))
    except MotionError:
        return [np.array([0.0, float(m.duration)]) for m in motions], "each clip's cycle"
    if len(keys[0]) % 2 == 0 and len(keys[0]) > 2:
        keys = [k[:-1] for k in keys]
    return keys, "heel strikes"


def short_names(names: Sequence[str], most: int = 18) -> list[str]:
    """Labels for several files: without extension and without the prefix and suffix they
    all share (``dataset-2_walk_normal_001.bvh``, ``dataset-2_run_normal_001.bvh`` -> ``walk``,
    ``run``), at most ``most`` characters."""
    import os

    def shared(words: list[str]) -> str:
        n = 0
        while all(len(w) > n and w[n] == words[0][n] for w in words):
            n += 1
        return words[0][:n]

    stems = [os.path.splitext(n)[0] for n in names]
    if len(stems) > 1:
        pre = shared(stems)
        suf = shared([s[::-1] for s in stems])[::-1]
        cut = [s[len(pre) : len(s) - len(suf)] for s in stems]
        if all(cut):
            stems = [c.strip("_- ") or c for c in cut]
    return [s if len(s) <= most else s[: most - 1] + "…" for s in stems]
