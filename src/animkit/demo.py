"""``make demo``: the main job on the built-in data.

Until the viewer exists this loads the built-in character and its motions, prints what
``animkit info`` prints for each, and writes their world joint positions with
``animkit positions`` (to ``out/demo/`` by default).
"""

from __future__ import annotations

import os
import sys

from .cli import main as cli_main
from .data import MOTION_NAMES


def main(out_dir: str = os.path.join("out", "demo")) -> int:
    os.makedirs(out_dir, exist_ok=True)
    for name in MOTION_NAMES:
        print(f"=== builtin:{name} " + "=" * 40)
        rc = cli_main(["info", f"builtin:{name}"])
        if rc:
            return rc
        for ext in ("json", "csv"):
            rc = cli_main(
                ["positions", f"builtin:{name}", "-o", os.path.join(out_dir, f"{name}.{ext}")]
            )
            if rc:
                return rc
        rc = cli_main(["convert", f"builtin:{name}", os.path.join(out_dir, f"{name}.bvh")])
        if rc:
            return rc
    print(f"\nThe built-in motions, their joint positions and BVH exports are in {out_dir}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
