"""BVH parse and forward-kinematics throughput, next to numpy's floor and to peers.

    python benchmarks/bench_bvh.py [--data ../shared/data] [--repeat 5] [--no-peers]

Prints three tables:

* parse: MB/s of ``animkit.load`` (file -> Motion with quaternions) against the fastest numpy
  text-to-float parse of the same numbers (``np.loadtxt`` on bytes or text, ``np.fromstring``),
  and against fairmotion, bvhtoolbox and bvh-python when they are installed;
* write: MB/s of ``animkit.io.bvh.format_bvh`` (motion -> BVH text) against Python's ``%g``
  formatting of the same channel values and ``np.savetxt``;
* forward kinematics: million joint-frames per second from channel values to world joint
  positions (Euler conversion included), against a plain numpy loop over joints (vectorised
  over frames) and the peers.

Everything runs on one core (thread pools pinned to 1). Inputs: CMU 01_01 (2752 frames x 31
joints, 2 MB) and the same data repeated 10 times (27,520 frames, 21 MB), plus a few other
files of the shared set.
"""

from __future__ import annotations

from _timing import best, one_core

one_core()

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import io  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import animkit  # noqa: E402
from animkit import rotations as R  # noqa: E402
from animkit.io.bvh import channels_to_arrays  # noqa: E402
from animkit.kinematics import joint_positions_arrays  # noqa: E402

HERE = Path(__file__).resolve().parent


def have(mod: str) -> bool:
    return importlib.util.find_spec(mod) is not None


def numbers_block(data: bytes) -> bytes:
    data = data.replace(b"\r\n", b"\n")
    m = re.search(rb"^\s*Frame Time:.*$", data, re.M | re.I)
    return data[m.end() + 1 :]


def repeated_file(src: Path, times: int, folder: Path) -> Path:
    data = src.read_bytes().replace(b"\r\n", b"\n")
    m = re.search(rb"^\s*Frame Time:.*\n", data, re.M | re.I)
    head, body = data[: m.end()], data[m.end() :]
    if not body.endswith(b"\n"):
        body += b"\n"
    n = int(re.search(rb"Frames:\s*(\d+)", head).group(1))
    head = re.sub(rb"Frames:\s*\d+", b"Frames: " + str(n * times).encode(), head)
    out = folder / f"{src.stem}_x{times}.bvh"
    out.write_bytes(head + body * times)
    return out


# ------------------------------------------------------------------------------- floors


def numpy_floor(numbers: bytes, repeat: int) -> tuple[float, str]:
    text = numbers.decode("latin-1")
    cands = {
        "loadtxt(bytes)": lambda: np.loadtxt(io.BytesIO(numbers), comments=None, ndmin=2),
        "loadtxt(str)": lambda: np.loadtxt(io.StringIO(text), comments=None, ndmin=2),
        "fromstring": lambda: np.fromstring(numbers, sep=" "),
    }
    times = {k: best(f, repeat) for k, f in cands.items()}
    k = min(times, key=times.get)
    return times[k], k


def numpy_fk_from_channels(skeleton, values):
    """Plain numpy: Euler -> matrices per joint (vectorised over frames), then a loop over
    joints with batched matmul."""
    from animkit.io.bvh import channel_layout

    rot_idx, rot_axis, pos_idx = channel_layout(skeleton)
    f = values.shape[0]
    j = len(skeleton)
    wr = np.empty((f, j, 3, 3))
    wp = np.empty((f, j, 3))
    for i in range(j):
        order = "".join("XYZ"[a] for a in rot_axis[i])
        m = R.euler_to_matrix(values[:, rot_idx[i]], order, degrees=True)
        if i == 0:
            t = np.broadcast_to(skeleton.offsets[0], (f, 3)).copy()
            for a in range(3):
                if pos_idx[0, a] >= 0:
                    t[:, a] = values[:, pos_idx[0, a]]
            wr[:, 0] = m
            wp[:, 0] = t
        else:
            p = skeleton.parents[i]
            wr[:, i] = wr[:, p] @ m
            wp[:, i] = wp[:, p] + wr[:, p] @ skeleton.offsets[i]
    return wp


# ------------------------------------------------------------------------------- peers


def peer_parsers():
    out = {}
    if have("fairmotion"):
        from fairmotion.data import bvh as fm_bvh

        out["fairmotion"] = lambda path: fm_bvh.load(str(path))
    if have("bvhtoolbox"):
        from bvhtoolbox import BvhTree, get_motion_data

        def _bt(path):
            tree = BvhTree(Path(path).read_text())
            return get_motion_data(tree)

        out["bvhtoolbox"] = _bt
    if have("bvh"):
        from bvh import Bvh

        def _bp(path):
            mocap = Bvh(Path(path).read_text())
            names = mocap.get_joints_names()
            return [mocap.frames_joint_channels(n, mocap.joint_channels(n)) for n in names]

        out["bvh"] = _bp
    return out


def peer_fk(path):
    """name -> (prepare, run) for world joint positions of every frame."""
    out = {}
    if have("fairmotion"):
        from fairmotion.data import bvh as fm_bvh

        motion = fm_bvh.load(str(path))
        out["fairmotion"] = lambda: motion.positions(local=False)
    if have("bvhtoolbox"):
        from bvhtoolbox import BvhTree, get_affines

        tree = BvhTree(Path(path).read_text())
        names = tree.get_joints_names()
        out["bvhtoolbox"] = lambda: [get_affines(tree, n) for n in names]
    return out


# ------------------------------------------------------------------------------- main


def parse_row(f: Path, peers: dict, args) -> list[str]:
    raw = f.read_bytes()
    mb = len(raw) / 1e6
    nums = numbers_block(raw)
    t_floor, how = numpy_floor(nums, args.repeat)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_ours = best(lambda: animkit.load(f), args.repeat)
        frames = animkit.load(f).num_frames
    row = [
        f.stem[:14],
        f"{mb:.1f}",
        str(frames),
        f"{len(nums) / 1e6 / t_floor:.0f} ({how.split('(')[0]})",
        f"{mb / t_ours:.0f}",
        f"{t_ours / t_floor:.2f}x",
    ]
    for fn in peers.values():
        if mb > args.peer_limit_mb:
            row.append("skipped")
            continue
        try:
            t = best(lambda fn=fn: fn(f), 1)
            row.append(f"{mb / t:.2f} ({t_ours / t:.3f}x)")
        except Exception as exc:  # a peer that cannot read a file is a result too
            row.append(f"fails: {type(exc).__name__}")
    return row


def write_row(f: Path, args) -> list[str]:
    from animkit.io.bvh import format_bvh, motion_to_channels

    m = animkit.load(f)
    _, values = motion_to_channels(m)
    text = format_bvh(m)
    mb = len(text) / 1e6
    row_fmt = " ".join(["%.10g"] * values.shape[1]) + "\n"
    t_ours = best(lambda: format_bvh(m), args.repeat)
    t_py = best(lambda: "".join(row_fmt % tuple(r) for r in values.tolist()), args.repeat)
    t_sav = best(lambda: np.savetxt(io.StringIO(), values, fmt="%.10g"), args.repeat)
    return [
        f.stem[:14],
        f"{mb:.1f}",
        f"{mb / t_ours:.0f}",
        f"{mb / t_py:.0f}",
        f"{mb / t_sav:.0f}",
        f"{t_py / t_ours:.1f}x",
    ]


def fk_row(f: Path, args) -> list[str]:
    m = animkit.load(f)
    values = np.array(m.source.channel_values)
    sk = m.skeleton
    jf = m.num_frames * len(sk)

    def ours():
        rot, root, tr = channels_to_arrays(sk, values)
        return joint_positions_arrays(sk, rot, root, tr)

    rot, root, tr = channels_to_arrays(sk, values)
    t_ours = best(ours, args.repeat)
    t_conv = best(lambda: channels_to_arrays(sk, values), args.repeat)
    t_fk = best(lambda: joint_positions_arrays(sk, rot, root, tr), args.repeat)
    t_np = best(lambda: numpy_fk_from_channels(sk, values), max(1, args.repeat // 2))
    assert np.allclose(ours(), numpy_fk_from_channels(sk, values), atol=1e-9)
    row = [
        f.stem[:13],
        f"{jf:,}",
        f"{jf / t_ours / 1e6:.1f}",
        f"{jf / t_conv / 1e6:.1f}",
        f"{jf / t_fk / 1e6:.1f}",
        f"{jf / t_np / 1e6:.2f}",
        f"{t_np / t_ours:.1f}x",
    ]
    if not args.no_peers:
        pf = peer_fk(f) if f.stat().st_size / 1e6 <= args.peer_limit_mb else {}
        for name in ("fairmotion", "bvhtoolbox"):
            if name in pf:
                row.append(f"{jf / best(pf[name], 1) / 1e6:.3f}")
            else:
                row.append("-" if not have(name) else "skipped")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(HERE.parent.parent / "shared" / "data"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument(
        "--peer-limit-mb",
        type=float,
        default=3.0,
        help="skip peers on inputs larger than this (they take minutes)",
    )
    args = ap.parse_args(argv)
    data = Path(args.data)
    src = data / "bvh/cmu_cgspeed_fairmotion/01_01.bvh"
    if not src.exists():
        print(f"shared data not found at {data} (pass --data)", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="animkit-bench-"))
    big = repeated_file(src, 10, tmp)
    files = [
        src,
        big,
        data / "bvh/pymo/AV_8Walk_Meredith_HVHA_Rep1.bvh",
        data / "bvh/mocapbank_via_bvh-python/test_mocapbank.bvh",
    ]
    peers = {} if args.no_peers else peer_parsers()
    animkit.load(src)  # warm the compiled kernels (cached on disk after the first run)

    print(
        f"animkit {animkit.__version__}, numpy {np.__version__}, "
        f"Python {sys.version.split()[0]}, one core"
    )
    print(f"peers: {', '.join(peers) or 'none installed (see benchmarks/README.md)'}")
    print()
    print(
        f"BVH parse: file -> motion (MB/s, best of {args.repeat}; "
        "ratio = animkit time / numpy floor time)"
    )
    cols = ["file", "MB", "frames", "numpy floor", "animkit", "ratio", *peers]
    print("  ".join(f"{c:>14}" for c in cols))
    for f in files:
        print("  ".join(f"{c:>14}" for c in parse_row(f, peers, args)))
    print("  (peer cells: MB/s and animkit's time as a fraction of the peer's)")
    print()
    print(f"BVH write: motion -> text (MB/s of the output, best of {args.repeat})")
    cols = ["file", "MB", "animkit", "%g rows", "np.savetxt", "speedup"]
    print("  ".join(f"{c:>14}" for c in cols))
    for f in files:
        print("  ".join(f"{c:>14}" for c in write_row(f, args)))
    print("  (animkit includes the quaternion -> Euler conversion; the others only format)")
    print()
    print(
        "Forward kinematics: channel values -> world joint positions "
        f"(million joint-frames per second, best of {args.repeat})"
    )
    cols = [
        "file",
        "joint-frames",
        "animkit",
        "  euler->quat",
        "  quat->pos",
        "numpy loop",
        "speedup",
        *([] if args.no_peers else ["fairmotion", "bvhtoolbox"]),
    ]
    print("  ".join(f"{c:>13}" for c in cols))
    for f in files[:2]:
        print("  ".join(f"{c:>13}" for c in fk_row(f, args)))
    print(
        "  (euler->quat and quat->pos are the two halves of the animkit column; fairmotion's "
        "figure starts from its stored matrices, i.e. without Euler conversion)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
