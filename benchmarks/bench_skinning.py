"""Skinning throughput: linear blend and dual-quaternion skinning against a naive numpy floor.

    python benchmarks/bench_skinning.py [--vertices 10000] [--frames 100] [--repeat 7]

Input: the built-in character's body (its first N vertices, 4 influences each, with normals)
posed by the built-in walk. Prints ns per vertex for one frame and ns per vertex-frame for a
batch, next to the naive gather-and-einsum formulation in the same run. One core.
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402

from animkit.data import load_character  # noqa: E402
from animkit.skinning import (  # noqa: E402
    dual_quaternion_skinning,
    lbs_batch,
    lbs_batch_planar,
    linear_blend_skinning,
)


def naive(bones, idx, w, verts, normals):
    """Gather each influence's bone matrix, transform, weight and sum (einsum)."""
    m = bones[..., idx, :, :]  # (F, V, K, 3, 4)
    p = np.einsum("fvkij,vj->fvki", m[..., :3], verts) + m[..., 3]
    pos = np.einsum("vk,fvki->fvi", w, p)
    n = np.einsum("vk,fvkij,vj->fvi", w, m[..., :3], normals)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return pos, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vertices", type=int, default=10_000)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    char = load_character()
    sm = char.meshes[0]
    n = min(args.vertices, sm.mesh.num_vertices)
    verts = np.ascontiguousarray(sm.mesh.vertices[:n])
    normals = np.ascontiguousarray(sm.mesh.normals[:n])
    idx = np.ascontiguousarray(sm.bone_indices[:n])
    w = np.ascontiguousarray(sm.bone_weights[:n])
    walk = char.motion("walk").to_motion(fps=args.frames / char.motion("walk").duration)[
        : args.frames
    ]
    bones_all = char.bone_matrices(walk)[0]  # (F, B, 3, 4)
    bones1 = bones_all[:1]
    f = bones_all.shape[0]
    print(
        f"{n} vertices x {idx.shape[1]} influences, {bones_all.shape[1]} bones, "
        "positions + normals, one core"
    )
    print()
    # warm up the compiled kernels
    linear_blend_skinning(bones1, idx, w, verts, normals)
    dual_quaternion_skinning(bones1, idx, w, verts, normals)

    rows = []
    t_naive1 = best(lambda: naive(bones1, idx, w, verts, normals), args.repeat)
    t_lbs1 = best(lambda: linear_blend_skinning(bones1, idx, w, verts, normals), args.repeat)
    t_dqs1 = best(lambda: dual_quaternion_skinning(bones1, idx, w, verts, normals), args.repeat)
    rows.append(("single frame", "ns / vertex", t_lbs1 / n, t_dqs1 / n, None, t_naive1 / n))
    t_naive = best(lambda: naive(bones_all, idx, w, verts, normals), max(1, args.repeat // 3))
    t_gemm64 = best(lambda: lbs_batch(bones_all, idx, w, verts, normals), args.repeat)
    t_gemm32 = best(
        lambda: lbs_batch(bones_all, idx, w, verts, normals, dtype=np.float32), args.repeat
    )
    out_p = np.empty((f, 3, n), np.float32)
    out_n = np.empty((f, 3, n), np.float32)
    t_gemm32v = best(
        lambda: lbs_batch_planar(
            bones_all,
            idx,
            w,
            verts,
            normals,
            dtype=np.float32,
            out_positions=out_p,
            out_normals=out_n,
        ),
        args.repeat,
    )
    t_dqs = best(lambda: dual_quaternion_skinning(bones_all, idx, w, verts, normals), args.repeat)
    rows.append(
        (
            f"{f}-frame batch",
            "ns / vertex-frame",
            t_gemm64 / (n * f),
            t_dqs / (n * f),
            t_gemm32 / (n * f),
            t_gemm32v / (n * f),
            t_naive / (n * f),
        )
    )
    rows[0] = (*rows[0][:5], None, rows[0][5])
    head = ["", "unit", "LBS (float64)", "DQS", "LBS (float32)", "LBS f32 reused", "naive einsum"]
    print("  ".join(f"{h:>18}" for h in head))
    for r in rows:
        cells = [r[0], r[1]] + ["-" if x is None else f"{x * 1e9:.1f}" for x in r[2:]]
        print("  ".join(f"{c:>18}" for c in cells))
    print()
    print(
        "single frame: compiled per-vertex loop (blended matrix, then one transform); batch: LBS as"
    )
    print(
        "one matrix product (weights x stacked per-frame bone matrices, BLAS), DQS as the loop per"
    )
    print(
        "frame. 'reused' writes planar (F, 3, V) results into caller-owned buffers, as a "
        "renderer or"
    )
    print("a data pipeline would; the other columns allocate fresh (F, V, 3) arrays on every call.")
    # agreement of the paths
    a = lbs_batch(bones_all, idx, w, verts, normals, dtype=np.float32)[0]
    b = naive(bones_all, idx, w, verts, normals)[0]
    print(f"max |float32 batch - naive| = {np.abs(a - b).max():.2e} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
