"""Viewer server-side cost per frame: posing a 75-joint skeleton with a skinned mesh.

    python benchmarks/bench_viewer.py [--frames 300]

The 75-joint LAFAN1/Geno skeleton (shared data) with a rigid-parts skin over every bone; per
frame the viewer samples the posture, runs forward kinematics and sends the bone transforms,
joint points and bone lines to the page (viser queues them). Measured with no browser
connected and with one headless client is not needed: the cost is the server's. Prints the
median and 95th percentile per frame against the motion's frame interval.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    import argparse

    import animkit
    from animkit.data.rigid import rigid_parts
    from animkit.skinning import Character
    from animkit.viewer.framework import CharacterView, Viewer
    from animkit.viewer.library import Entry, Library

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(HERE.parent.parent / "shared" / "data"))
    ap.add_argument("--frames", type=int, default=300)
    args = ap.parse_args(argv)
    path = Path(args.data) / "bvh/lafan1_resolved/Geno_stance.bvh"
    if not path.exists():
        print(f"needs {path}", file=sys.stderr)
        return 2
    motion = animkit.load(path)
    # a moving clip on that skeleton: the stance frame with a sinusoidal sway on every joint
    f = args.frames
    t = np.arange(f) / 30.0
    rot = np.repeat(motion.rotations[:1], f, axis=0).copy()
    wob = animkit.rotations.quat_from_axis_angle([0.0, 0.0, 1.0], 0.2 * np.sin(2 * np.pi * t))
    rot[:, 1:] = animkit.rotations.quat_mul(rot[:, 1:], wob[:, None])
    clip = animkit.Motion(
        motion.skeleton,
        rot,
        np.repeat(motion.root_positions[:1], f, 0),
        1 / 30,
        translations=np.repeat(motion.translations[:1], f, 0)
        if motion.translations is not None
        else None,
    )
    char = Character(motion.skeleton, [rigid_parts(motion.skeleton)], name="geno")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = Viewer(Library([]), port=port, test_mode=True, threaded=False)
    try:
        entry = Entry("geno", [clip], char, height=170.0)
        view = CharacterView(viewer, "/bench", entry)
        times = []
        for k in range(f):
            t0 = time.perf_counter()
            view.update(clip.posture_at(k / 30.0))
            times.append(time.perf_counter() - t0)
        times = np.array(times[10:])
        sk = motion.skeleton
        print(
            f"{len(sk)} joints, {char.meshes[0].mesh.num_vertices} skinned vertices, "
            f"{len(times)} frames"
        )
        print(
            f"server-side per frame: median {np.median(times) * 1e3:.2f} ms, "
            f"95th percentile {np.percentile(times, 95) * 1e3:.2f} ms "
            f"(frame interval {1000 / 30:.1f} ms; target < 5 ms)"
        )
    finally:
        viewer.stop()
    return 0


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    sys.exit(main())
