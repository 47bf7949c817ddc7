"""Retargeting speed and quality, one core.

    python benchmarks/bench_retarget.py [--repeat 5]

CMU 01_01 (2752 frames at 120 fps, 31 joints, from ../shared/data) retargeted onto the built-in
humanoid, the Bandai Namco skeleton and the delfem2 copy's skeleton: :func:`guess_mapping`
alone, and :func:`retarget` without the foot pinning, with the default pinning to the source's
own foot path (``pin_feet="source"``) and with the feet held still per contact (``"fixed"``;
analytic leg IK). Limit: 1 s for the full retarget. Each row also gives the self-check
(:func:`retarget_report`): the mean and largest bone-direction error and the foot sliding
of source and result in body heights per second. Wall time is the best of ``--repeat`` runs
(the machine may be loaded), CPU time of that process alongside.
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from animkit.data import humanoid_skeleton  # noqa: E402
from animkit.io import load  # noqa: E402
from animkit.retarget import guess_mapping, retarget, retarget_report  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
LIMIT_S = 1.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--data", type=Path, default=DATA, help="the shared data folder")
    args = ap.parse_args()
    if not (args.data / "MANIFEST.md").is_file():
        print(f"shared data not found at {args.data} (use --data)", file=sys.stderr)
        return 2
    src = load(args.data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh")
    targets = {
        "built-in humanoid": humanoid_skeleton(),
        "Bandai Namco": load(args.data / "bvh/bandai_namco/dataset-1_walk_normal_002.bvh").skeleton,
        "delfem2 jump.bvh": load(args.data / "bvh/cmu_cgspeed_delfem2/jump.bvh").skeleton,
    }
    retarget(src, targets["built-in humanoid"])  # compile the IK kernels outside the timing
    print(f"CMU 01_01: {src.num_frames} frames, {len(src.skeleton)} joints; limit {LIMIT_S} s")
    head = (
        f"{'target':<18} {'case':<12} {'wall ms':>8} {'cpu ms':>7} {'dir mean':>9} "
        f"{'dir max':>8} {'slide src':>10} {'slide res':>10} {'ok':>3}"
    )
    print(head)
    print("-" * len(head))
    worst = 0.0
    for name, sk in targets.items():
        mapping = guess_mapping(src, sk)
        t = best(lambda sk=sk: guess_mapping(src, sk), args.repeat)
        print(f"{name:<18} {'mapping':<12} {t * 1e3:8.1f} {'':>7}")
        for case, pin in (("no pinning", False), ("pin source", "source"), ("pin fixed", "fixed")):
            c0 = time.process_time()
            t = best(lambda sk=sk, pin=pin: retarget(src, sk, pin_feet=pin), args.repeat)
            cpu = (time.process_time() - c0) / args.repeat
            res = retarget(src, sk, mapping=mapping, pin_feet=pin)
            rep = retarget_report(src, res, mapping)
            ok = t < LIMIT_S
            if pin:
                worst = max(worst, t)
            print(
                f"{name:<18} {case:<12} {t * 1e3:8.1f} {cpu * 1e3:7.1f} "
                f"{rep.mean_direction_error:8.2f}° {rep.max_direction_error:7.2f}° "
                f"{rep.source_sliding_rel:10.4f} {rep.result_sliding_rel:10.4f} "
                f"{'yes' if ok else 'NO':>3}"
            )
    print("sliding in body heights per second, over the source's foot contacts")
    print(f"slowest full retarget: {worst * 1e3:.1f} ms (limit {LIMIT_S * 1e3:.0f} ms)")
    return 0 if worst < LIMIT_S else 1


if __name__ == "__main__":
    sys.exit(main())
