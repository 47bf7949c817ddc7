"""Foot sliding of blended walks: alignment by key times, by DTW, and none, next to the inputs'.

    python benchmarks/bench_blending.py [--data ../shared/data] [--all] [--weight 0.5]

Every pair of walks of the Bandai Namco locomotion corpus (one 22-joint skeleton, 30 fps, cm)
is blended 50/50 (``--weight``) by :func:`animkit.blending.blend_motions` with
``align="keytimes"`` (heel strikes), ``"dtw"`` and ``"none"``; the table gives each blend's
foot sliding (:func:`animkit.contacts.foot_sliding`: mean horizontal speed of planted feet,
cm/s) next to the two inputs' own. By default a subset of 6 walks (15 pairs, about a
minute); ``--all`` takes every walk of the corpus (24 files, 276 pairs).
"""

from __future__ import annotations

from _timing import one_core

one_core()

import argparse  # noqa: E402
import itertools  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import animkit  # noqa: E402
from animkit.blending import blend_motions  # noqa: E402
from animkit.contacts import foot_sliding  # noqa: E402
from animkit.errors import MotionError  # noqa: E402

SUBSET = (
    "dataset-2_walk_normal_001",
    "dataset-2_walk_normal_004",
    "dataset-1_walk_happy_002",
    "dataset-1_walk_tired_002",
    "dataset-1_walk_proud_002",
    "dataset-2_walk-turn-left_normal_003",
)
ALIGNS = ("keytimes", "dtw", "none")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared/data"
    )
    ap.add_argument("--all", action="store_true", help="every walk of the corpus")
    ap.add_argument("--weight", type=float, default=0.5, help="weight of the second walk")
    args = ap.parse_args(argv)
    loco = args.data / "bvh/bandai_namco/locomotion"
    if not loco.is_dir():
        print(f"locomotion corpus not found at {loco} (pass --data)", file=sys.stderr)
        return 2
    names = sorted(p.stem for p in loco.glob("*walk*.bvh")) if args.all else list(SUBSET)
    walks = {n: animkit.load(loco / f"{n}.bvh") for n in names}
    own = {n: foot_sliding(m) for n, m in walks.items()}
    w = np.array([1.0 - args.weight, args.weight])
    print(f"{len(names)} walks, {len(names) * (len(names) - 1) // 2} pairs, weights {w.tolist()}")
    print("foot sliding, cm/s (mean horizontal speed of planted feet)")
    head = f"{'walk A':36s} {'walk B':36s} {'A':>6s} {'B':>6s} {'mean':>6s}"
    print(head + "".join(f" {a:>8s}" for a in ALIGNS))
    results = {a: [] for a in ALIGNS}
    inputs = []
    t0 = time.perf_counter()
    for a, b in itertools.combinations(names, 2):
        mean = w[0] * own[a] + w[1] * own[b]
        cells = []
        for al in ALIGNS:
            try:
                s = foot_sliding(blend_motions([walks[a], walks[b]], w, align=al))
            except MotionError:
                s = float("nan")
            results[al].append(s)
            cells.append(s)
        inputs.append(mean)
        row = f"{a:36s} {b:36s} {own[a]:6.1f} {own[b]:6.1f} {mean:6.1f}"
        print(row + "".join(f" {c:8.1f}" for c in cells), flush=True)
    inputs = np.array(inputs)
    print()
    print(
        f"{'summary (median over pairs)':36s} {'':36s} {'':6s} {'':6s} {np.nanmedian(inputs):6.1f}"
        + "".join(f" {np.nanmedian(results[a]):8.1f}" for a in ALIGNS)
    )
    ratio = {a: np.nanmedian(np.array(results[a]) / inputs) for a in ALIGNS}
    print(
        f"{'median ratio blend / inputs':36s} {'':36s} {'':6s} {'':6s} {1.0:6.2f}"
        + "".join(f" {ratio[a]:8.2f}" for a in ALIGNS)
    )
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
