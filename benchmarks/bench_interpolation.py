"""Interpolation speed and keyframe reduction, one core.

    python benchmarks/bench_interpolation.py [--data ../shared/data] [--repeat 7]

Claims (issue 7, item 9), each next to a plain-numpy peer in the same run:

* ``interpolate`` of a 10,000-frame pair of a 31-joint skeleton (CMU 01_01 frames): well under
  20 ms (peer: :func:`animkit.rotations.quat_slerp` on the same arrays);
* ``blend`` of 4 postures x 75 joints (MakeHuman zombieWalk1): under 0.2 ms (peer: the chordal
  mean :func:`animkit.rotations.quat_average`, a different, cheaper mean);
* ``reduce_keyframes`` on CMU 01_01 (2752 frames at 120 fps): under 2 s;
* ``BlendSpace.weights`` (4 Bandai examples, measured speed and turn rate): under 50 us.

Then keys per second and the largest joint position error of ``reduce_keyframes`` on shared
files, at a tolerance of 1/170 of each body's height (1 cm for a 1.7 m person).
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import animkit  # noqa: E402
from animkit.blending import BlendSpace  # noqa: E402
from animkit.contacts import body_height  # noqa: E402
from animkit.interpolation import blend, interpolate, reduce_keyframes  # noqa: E402
from animkit.rotations import quat_average, quat_slerp  # noqa: E402

REDUCE_FILES = (
    "bvh/cmu_cgspeed_fairmotion/01_01.bvh",
    "bvh/cmu_cgspeed_delfem2/walk.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_walk_normal_001.bvh",
    "bvh/bandai_namco/locomotion/dataset-1_walk_happy_002.bvh",
    "bvh/bandai_namco/locomotion/dataset-2_run_normal_001.bvh",
    "bvh/bandai_namco/dataset-1_kick_normal_001.bvh",
    "bvh/bvh-toolbox/walk01.bvh",
    "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared/data"
    )
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    data = args.data
    if not (data / "MANIFEST.md").is_file():
        print(f"shared data not found at {data} (pass --data)", file=sys.stderr)
        return 2
    cmu = animkit.load(data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    sk = cmu.skeleton
    reps = -(-10_000 // cmu.num_frames)
    ra = np.tile(cmu.rotations, (reps, 1, 1))[:10_000]
    rb = np.tile(cmu.rotations[::-1], (reps, 1, 1))[:10_000]
    pa = np.tile(cmu.root_positions, (reps, 1))[:10_000]
    a = animkit.Motion(sk, ra, pa, cmu.frame_time)
    b = animkit.Motion(sk, rb, pa[::-1], cmu.frame_time)
    w = np.linspace(0, 1, 10_000)
    interpolate(a, b, w)  # compile
    rows = []
    t_int = best(lambda: interpolate(a, b, w), args.repeat)
    t_int_peer = best(lambda: quat_slerp(ra, rb, w[:, None]), args.repeat)
    rows.append(
        (
            "interpolate 10,000 frames x 31 joints",
            t_int * 1e3,
            "ms",
            20.0,
            f"quat_slerp arrays {t_int_peer * 1e3:.2f} ms",
        )
    )

    zombie = animkit.load(data / "bvh/makehuman/zombieWalk1.bvh")
    ps = [zombie.posture(i) for i in (0, 8, 16, 24)]
    wb = np.array([0.1, 0.2, 0.3, 0.4])
    blend(ps, wb)
    q = np.stack([p.rotations for p in ps], axis=1)
    t_blend = best(lambda: [blend(ps, wb) for _ in range(100)], args.repeat) / 100
    t_blend_peer = best(lambda: [quat_average(q, wb) for _ in range(100)], args.repeat) / 100
    rows.append(
        (
            "blend 4 postures x 75 joints (Karcher)",
            t_blend * 1e3,
            "ms",
            0.2,
            f"quat_average (chordal) {t_blend_peer * 1e3:.3f} ms",
        )
    )

    tol_cmu = body_height(cmu) / 170.0
    t0 = time.perf_counter()
    km = reduce_keyframes(cmu, tol_cmu)
    t_red = time.perf_counter() - t0
    rows.append(
        (
            "reduce_keyframes CMU 01_01 (squad)",
            t_red,
            "s",
            2.0,
            f"{km.key_times.size} keys, tolerance {tol_cmu:.3f} units",
        )
    )

    loco = data / "bvh/bandai_namco/locomotion"
    ex = [
        animkit.load(loco / f"{n}.bvh")
        for n in (
            "dataset-2_walk_normal_001",
            "dataset-2_walk-turn-left_normal_001",
            "dataset-2_walk-turn-right_normal_001",
            "dataset-2_run_normal_001",
        )
    ]
    for method in ("gradient_band", "barycentric", "rbf"):
        bs = BlendSpace(ex, method=method)
        p = bs.parameters.mean(axis=0) + 0.1 * np.ptp(bs.parameters, axis=0)
        bs.weights(p)
        t_w = best(lambda bs=bs, p=p: [bs.weights(p) for _ in range(1000)], args.repeat) / 1000
        rows.append((f"BlendSpace.weights ({method})", t_w * 1e6, "us", 50.0, "4 examples, 2D"))

    print("one core; best of", args.repeat)
    print(f"{'claim':44s} {'time':>10s}  {'limit':>8s}  ok   peer / note")
    for name, v, unit, lim, note in rows:
        ok = "yes" if v < lim else "NO "
        print(f"{name:44s} {v:8.3f} {unit:2s} {lim:6.3g} {unit:2s}  {ok}  {note}")

    print()
    print("reduce_keyframes (squad) at 1/170 of body height:")
    print(
        f"{'file':58s} {'frames':>6s} {'fps':>5s} {'tol':>7s} {'keys':>5s} {'keys/s':>7s} "
        f"{'max err':>8s} {'linear keys/s':>13s} {'s':>5s}"
    )
    for rel in REDUCE_FILES:
        path = data / rel
        if not path.is_file():
            continue
        m = animkit.load(path)
        tol = body_height(m) / 170.0
        t0 = time.perf_counter()
        km = reduce_keyframes(m, tol)
        el = time.perf_counter() - t0
        lin = reduce_keyframes(m, tol, "linear")
        back = km.to_motion(m.fps)
        err = float(np.linalg.norm(back.joint_positions() - m.joint_positions(), axis=-1).max())
        print(
            f"{rel:58s} {m.num_frames:6d} {m.fps:5.0f} {tol:7.3f} {km.key_times.size:5d} "
            f"{km.key_times.size / m.duration:7.1f} {err:8.4f} "
            f"{lin.key_times.size / m.duration:13.1f} {el:5.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
