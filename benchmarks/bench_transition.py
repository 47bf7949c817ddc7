"""Transitions: speed of crossfade / inertialize on long clips, the transition search, the
Sequencer's step, and junction figures (foot sliding, largest frame step) per method.

    python benchmarks/bench_transition.py [--data ../shared/data] [--frames 10000]

* crossfade / inertialize (three methods) / connect of two ``--frames``-frame clips (the
  built-in walk and run at 30 fps looped to that length, 21 joints), best of 5;
* find_transition between two Bandai Namco walks (22 joints, all frames), and on 3,000
  frames of each looped (a few-thousand-frame pair);
* find_transition on 10,000 frames of each: time and peak traced memory (the cost matrix
  is computed in blocks of rows: O(block x nb), not the full na x nb);
* Sequencer.step for the built-in walk (21 joints), CMU 01_01's skeleton (31 joints) and the
  Bandai walks (22 joints, the body under a static joint_Root), mean per step; one step of
  1e6 s (whole repeats skipped) plus the next step;
* for the Bandai walk pairs: foot sliding (cm/s, :func:`animkit.contacts.foot_sliding`) of
  the inputs' clips and of the joined motions, and the largest joint step per frame at the
  junction relative to the inputs' own largest step.
Targets (issue 10): crossfade / inertialize of two 10,000-frame clips under 50 ms each.
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from animkit import transition as T  # noqa: E402
from animkit.contacts import foot_sliding  # noqa: E402
from animkit.data import builtin_motion  # noqa: E402
from animkit.io import load_motion  # noqa: E402

WALKS = ("dataset-2_walk_normal_001", "dataset-1_walk_happy_002", "dataset-2_walk_normal_003")


def _looped(name: str, frames: int):
    m = builtin_motion(name)
    return m.sample(np.arange(frames) * m.frame_time, mode="loop")


def _max_step(m) -> float:
    p = m.joint_positions()
    return float(np.linalg.norm(np.diff(p, axis=0), axis=-1).max())


def _step_time(clips, steps: int = 300) -> float:
    s = T.Sequencer(clips)
    dt = 1.0 / 60.0
    s.step(dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        s.step(dt)
    return (time.perf_counter() - t0) / steps


def _long_step(clips) -> float:
    """One step of a million seconds (whole repeats skipped) and the step after it."""
    s = T.Sequencer(clips, mode="inertialization")
    t0 = time.perf_counter()
    s.step(1e6)
    s.step(1.0 / 60.0)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared/data"
    )
    ap.add_argument("--frames", type=int, default=10000)
    args = ap.parse_args(argv)

    a, b = _looped("walk", args.frames), _looped("run", args.frames)
    ca, cb = T.Clip(a), T.Clip(b)
    rows = []
    T.crossfade(ca, cb)  # warm the compiled kernels
    T.inertialize(ca, cb)
    for label, fn in (
        ("crossfade (Clips, 25% blend)", lambda: T.crossfade(ca, cb)),
        ("crossfade (Motions, 0.3 s)", lambda: T.crossfade(a, b)),
        ("inertialize spring", lambda: T.inertialize(ca, cb)),
        ("inertialize polynomial", lambda: T.inertialize(ca, cb, method="polynomial")),
        ("inertialize dead_blending", lambda: T.inertialize(ca, cb, method="dead_blending")),
        ("connect (facing)", lambda: T.connect(ca, cb)),
    ):
        rows.append((label, f"{args.frames} + {args.frames}", best(fn, 5) * 1e3, "< 50"))

    data = args.data
    bandai = []
    if (data / "MANIFEST.md").is_file():
        loc = data / "bvh/bandai_namco/locomotion"
        bandai = [load_motion(loc / f"{n}.bvh") for n in WALKS]
        m0, m1 = bandai[0], bandai[1]
        t = best(lambda: T.find_transition(m0, m1), 3)
        rows.append(("find_transition (Bandai walks)", f"{len(m0)} x {len(m1)}", t * 1e3, ""))
        big0 = m0.sample(np.arange(3000) * m0.frame_time, mode="loop")
        big1 = m1.sample(np.arange(3000) * m1.frame_time, mode="loop")
        t = best(lambda: T.find_transition(big0, big1), 1)
        rows.append(("find_transition (looped)", "3000 x 3000", t * 1e3, ""))
        big0 = m0.sample(np.arange(10000) * m0.frame_time, mode="loop")
        big1 = m1.sample(np.arange(10000) * m1.frame_time, mode="loop")
        tracemalloc.start()
        t0 = time.perf_counter()
        T.find_transition(big0, big1)
        t = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        rows.append((f"find_transition (peak {peak:.0f} MB)", "10000 x 10000", t * 1e3, ""))

    w = builtin_motion("walk")
    ft = w.frame_time
    wc = T.Clip(w, begin=0, end=60 * ft, blend_in=15 * ft, blend_out=45 * ft)
    rows.append(("Sequencer.step built-in", "21 joints", _step_time([wc]) * 1e3, "< 1"))
    if bandai:
        cmu = load_motion(data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
        cc = T.Clip(cmu[:600])
        rows.append(("Sequencer.step CMU 01_01", "31 joints", _step_time([cc]) * 1e3, "< 1"))
        bc = [T.Clip.from_gait(m) for m in bandai]
        rows.append(("Sequencer.step Bandai", "22 joints", _step_time(bc) * 1e3, "< 1"))
        rows.append(("Sequencer.step(1e6 s) Bandai", "22 joints", _long_step(bc) * 1e3, "< 50"))

    print(f"{'operation':34s} {'size':>14s} {'ms':>9s} {'target':>7s}")
    for label, size, ms, target in rows:
        print(f"{label:34s} {size:>14s} {ms:9.2f} {target:>7s}")

    if bandai:
        print()
        print("Bandai walk pairs (from_gait clips): foot sliding cm/s, largest step / inputs'")
        print(f"{'pair':44s} {'inputs':>13s} {'method':>14s} {'sliding':>8s} {'step':>6s}")
        clips = [T.Clip.from_gait(m) for m in bandai]
        for i, j in ((0, 1), (1, 2), (0, 2)):
            x, y = clips[i], clips[j]
            s_in = f"{foot_sliding(x.segment()):.1f} / {foot_sliding(y.segment()):.1f}"
            ref = max(_max_step(x.segment()), _max_step(y.segment()))
            pair = f"{WALKS[i][10:]} > {WALKS[j][10:]}"
            for label, fn, kw in (
                ("connect", T.connect, {}),
                ("connect foot", T.connect, {"align": "segment:Foot_R"}),
                ("crossfade", T.crossfade, {}),
                ("inert spring", T.inertialize, {}),
                ("inert poly", T.inertialize, {"method": "polynomial"}),
                ("inert dead", T.inertialize, {"method": "dead_blending"}),
            ):
                m = fn(x, y, **kw)
                print(
                    f"{pair:44s} {s_in:>13s} {label:>14s} {foot_sliding(m):8.1f} "
                    f"{_max_step(m) / ref:6.2f}"
                )
                pair, s_in = "", ""
    return 0


if __name__ == "__main__":
    sys.exit(main())
