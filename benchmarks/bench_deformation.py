"""Motion warping, time warping and foot-skate cleanup: speed, and foot sliding before/after.

    python benchmarks/bench_deformation.py [--repeat 3] [--data ../shared/data]

1. ``warp`` of a 10,000-frame motion (the built-in walk at 120 fps, 21 joints, repeated), a
   1.2 s window and a window over the whole motion, next to its floor in the same run: one
   quaternion product per joint-frame of the window (numpy) on a copy of the arrays.
2. ``time_warp`` of the same motion through PCHIP knots (slow motion to half speed in the
   middle), next to its floor: ``Motion.sample_arrays`` at the same source times.
3. ``cleanup_foot_skate`` of CMU 01_01 (2,752 frames; limit 1 s), the Bandai Namco walks, two
   Z-up MakeHuman walks (measured in Y-up) and the built-in walk, with the sliding
   before/after (``foot_sliding`` with the same contacts), the share removed, the largest
   joint deviation and frame-to-frame move (body heights).

Wall times are the best of ``--repeat`` runs on one core; the first call of each is made before
timing (numba kernels load from the cache).
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import animkit  # noqa: E402
from animkit import Motion  # noqa: E402
from animkit.contacts import foot_contacts  # noqa: E402
from animkit.data import builtin_motion  # noqa: E402
from animkit.deformation import (  # noqa: E402
    cleanup_foot_skate,
    foot_skate_report,
    time_warp,
    warp,
)
from animkit.editing import convert  # noqa: E402
from animkit.rotations import quat_mul  # noqa: E402
from animkit.up_axis import detect_up  # noqa: E402

FRAMES = 10_000
CLEANUP_LIMIT = 1.0  # seconds, CMU 01_01
SKATE_FILES = (
    "bvh/cmu_cgspeed_fairmotion/01_01.bvh",
    "bvh/bandai_namco/locomotion/dataset-1_walk_active_002.bvh",
    "bvh/bandai_namco/locomotion/dataset-1_walk_old_002.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_walk-turn-left_normal_001.bvh",
    "bvh/cmu_cgspeed_delfem2/walk.bvh",
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",
    "bvh/makehuman/zombieWalk1.bvh",  # Z-up: cleaned in Y-up, returned in Z-up
    "bvh/makehuman/walk1.bvh",  # feet moving > 8 units/s throughout: no contacts found
)


def long_motion() -> Motion:
    walk = builtin_motion("walk", 120)
    reps = -(-FRAMES // (walk.num_frames - 1))
    rot = np.concatenate([walk.rotations[:-1]] * reps)[:FRAMES]
    step = walk.root_positions[-1] - walk.root_positions[0]
    root = np.concatenate([walk.root_positions[:-1] + i * step for i in range(reps)])[:FRAMES]
    return Motion(walk.skeleton, rot, root, walk.frame_time, name="walk_x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data"
    )
    args = ap.parse_args()
    rep = max(args.repeat, 1)

    m = long_motion()
    key_t = m.duration / 2
    key = m.posture_at(key_t + 0.4)
    rows = []
    for label, bi, bo in (("1.2 s window", 0.6, 0.6), ("whole motion", key_t, m.duration - key_t)):
        warp(m, key_t, key, blend_in=bi, blend_out=bo)
        t = best(lambda bi=bi, bo=bo: warp(m, key_t, key, blend_in=bi, blend_out=bo), rep)
        n = int(np.count_nonzero(np.abs(m.times - key_t) <= max(bi, bo)))
        off = np.broadcast_to(key.rotations, (n, len(m.skeleton), 4))

        def floor(n=n, off=off):
            rot = np.array(m.rotations)
            rot[:n] = quat_mul(off, rot[:n])

        f = best(floor, rep)
        rows.append((f"warp, {label} ({n} frames)", t, f))
    knots = [(0.0, 0.0), (20.0, 20.0), (60.0, 40.0), (m.duration + 20.0, m.duration)]
    src = time_warp(m, knots)
    t = best(lambda: time_warp(m, knots), rep)
    times = np.clip(
        np.interp(src.times, [k[0] for k in knots], [k[1] for k in knots]), 0, m.duration
    )
    f = best(lambda: m.sample_arrays(times), rep)
    rows.append((f"time_warp, PCHIP knots ({src.num_frames} frames)", t, f))
    print(f"\n{FRAMES}-frame motion, {len(m.skeleton)} joints, best of {rep}")
    print(f"{'case':48s} {'time ms':>9s} {'floor ms':>9s} {'x floor':>8s}")
    for name, t, f in rows:
        print(f"{name:48s} {1e3 * t:9.2f} {1e3 * f:9.2f} {t / f:8.1f}")

    print(f"\nfoot-skate cleanup (blend 0.1 s), best of {rep}; sliding in units/s, same contacts")
    head = (
        f"{'motion':44s} {'frames':>6s} {'ms':>7s} {'slide before':>12s} {'after':>8s} "
        f"{'removed':>7s} {'max dev/h':>9s} {'jump/h b->a':>13s}"
    )
    print(head)
    cases = [(p, lambda p=p: animkit.load(args.data / p)) for p in SKATE_FILES]
    cases.append(("builtin:walk (30 fps)", lambda: builtin_motion("walk", 30)))
    for name, load in cases:
        if not name.startswith("builtin") and not (args.data / name).is_file():
            print(f"{name:44s} (missing; --data)")
            continue
        mo = load()
        up = detect_up(mo)  # contacts are found in Y-up (the cleanup turns Z-up files)
        c = foot_contacts(mo if up in (None, "y") else convert(mo, up=up))
        out = cleanup_foot_skate(mo, c)
        t = best(lambda mo=mo, c=c: cleanup_foot_skate(mo, c), rep)
        r = foot_skate_report(mo, out, c)
        h = r.body_height
        flag = ""
        removed = "no cont" if np.isnan(r.sliding_drop) else f"{100 * r.sliding_drop:6.1f}%"
        if "01_01" in name:
            flag = "  ok" if t < CLEANUP_LIMIT else f"  OVER {CLEANUP_LIMIT:g} s"
        print(
            f"{name[-44:]:44s} {mo.num_frames:6d} {1e3 * t:7.1f} {r.sliding_before:12.4g} "
            f"{r.sliding_after:8.3g} {removed:>7s} {r.max_deviation / h:9.3f} "
            f"{r.max_jump_before / h:6.3f}->{r.max_jump_after / h:.3f}{flag}"
        )


if __name__ == "__main__":
    main()
