"""Offscreen rendering speed: frames per second for the built-in character at 640x480.

    python benchmarks/bench_render.py [--frames 120] [--size 640x480]

One core: Mesa's llvmpipe is limited to one thread (LP_NUM_THREADS=1) and BLAS too. Prints the
time per frame of the whole job (CPU skinning, geometry upload, drawing, read-back) next to the
drawing alone, the follow camera's framing (animkit.framing.Follower over the skinned vertices)
and the matplotlib floor (the slow fallback) on a few frames.
"""

from __future__ import annotations

import os

os.environ["LP_NUM_THREADS"] = "1"
from _timing import one_core

one_core()

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from animkit.data import load_character  # noqa: E402
from animkit.framing import Follower, direction_from_angles  # noqa: E402
from animkit.render import Renderer, Scene, SceneMesh, auto_camera  # noqa: E402
from animkit.skinning import linear_blend_skinning  # noqa: E402


def matplotlib_frame(verts, faces, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    w, h = size
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    tri = verts[faces]
    order = np.argsort(tri[:, :, 2].mean(axis=1))
    ax.add_collection(
        PolyCollection(tri[order][:, :, :2], facecolors=(0.88, 0.52, 0.33), edgecolors="none")
    )
    ax.set_xlim(verts[:, 0].min(), verts[:, 0].max())
    ax.set_ylim(verts[:, 1].min(), verts[:, 1].max())
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())
    plt.close(fig)
    return img


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--size", default="640x480")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    char = load_character()
    sm = char.meshes[0]
    walk = char.motion("walk").to_motion(60)
    poses = walk[: args.frames] if walk.num_frames >= args.frames else walk
    bones = char.bone_matrices(poses)[0]
    cam = auto_camera(walk.joint_positions(), aspect=w / h)
    r = Renderer(w, h)
    mesh = sm.mesh
    print(
        f"{mesh.num_vertices} vertices, {len(mesh.faces)} triangles, {w}x{h}, "
        "one core (llvmpipe, 1 thread)"
    )
    # warm-up
    v, n = linear_blend_skinning(
        bones[:1], sm.bone_indices, sm.bone_weights, mesh.vertices, mesh.normals
    )
    r.render(Scene([SceneMesh(v[0], n[0], mesh.faces)]), cam)
    follower = Follower(fov_y=40.0, aspect=w / h, direction=direction_from_angles(30, 15))
    t_total = []
    t_draw = []
    t_frame = []
    for k in range(len(bones)):
        t0 = time.perf_counter()
        v, n = linear_blend_skinning(
            bones[k : k + 1], sm.bone_indices, sm.bone_weights, mesh.vertices, mesh.normals
        )
        scene = Scene([SceneMesh(v[0], n[0], mesh.faces)])
        tf = time.perf_counter()
        follower.update(v[0], 1 / 60)
        t1 = time.perf_counter()
        r.render(scene, cam)
        t2 = time.perf_counter()
        t_total.append(t2 - t0)
        t_draw.append(t2 - t1)
        t_frame.append(t1 - tf)
    r.release()
    tt, td = np.median(t_total), np.median(t_draw)
    print(f"{'':28s} {'ms / frame':>12s} {'frames / s':>12s}")
    print(f"{'animkit (skin + draw)':28s} {tt * 1e3:12.2f} {1 / tt:12.1f}")
    print(f"{'  drawing + read-back only':28s} {td * 1e3:12.2f} {1 / td:12.1f}")
    tf = np.median(t_frame)
    print(f"{'  follow-camera framing':28s} {tf * 1e3:12.2f} {1 / tf:12.1f}")
    try:
        import matplotlib  # noqa: F401

        t0 = time.perf_counter()
        for _ in range(3):
            matplotlib_frame(v[0], mesh.faces, (w, h))
        tm = (time.perf_counter() - t0) / 3
        print(f"{'matplotlib fallback':28s} {tm * 1e3:12.2f} {1 / tm:12.1f}")
    except ImportError:
        print("matplotlib fallback: not installed (pip install matplotlib to compare)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
