"""Inverse kinematics speed and accuracy, one core, next to ikpy in the same run.

    python benchmarks/bench_ik.py [--targets 50] [--no-peers]

1. A 7-joint serial chain (7 hinges with limits, alternating axes, 0.15 m links, a 0.1 m
   tool end site; 1.15 m reach) solved to 1 mm from the straight rest pose, targets made by
   forward kinematics of random joint angles within the limits (seed 0): CCD, DLS and FABRIK
   (and pinv / transpose for reference) through a prepared :class:`animkit.ik.Solver`, and
   through :func:`animkit.ik.solve` (which also checks the input every call); ikpy (PyPI) on the
   same chain (same link offsets and axes), from the same start. Limit: 1 ms per solve.
2. The built-in humanoid, four effectors (both wrists, both ankles) solved together with DLS
   from the T-pose, targets from random postures within the limits. Limit: 5 ms per solve.
3. Analytic legs (both ankles, hip-knee-ankle) over a 10,000-frame motion (the built-in walk
   repeated, feet targets lifted 3 cm) by :func:`animkit.ik.solve_motion`. Limit: 50 ms.

Each row: median and worst wall time per solve, median iterations, largest error, share
converged; the analytic row also with the process's CPU time (on a loaded machine the wall time
includes waiting for the core).
"""

from __future__ import annotations

from _timing import one_core

one_core()

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from animkit import Motion, Posture, Skeleton, ik  # noqa: E402
from animkit.data import load_default  # noqa: E402
from animkit.rotations import euler_to_quat, quat_from_axis_angle  # noqa: E402

AXES = np.array(
    [[0, 0, 1], [1, 0, 0], [0, 0, 1], [1, 0, 0], [0, 0, 1], [1, 0, 0], [0, 0, 1]], float
)
LINK = 0.15
TOOL = 0.10
LIMIT = np.deg2rad(150.0)


def chain_skeleton() -> Skeleton:
    """The 7-hinge chain: a fixed base, hinges j1..j7 along +Y, a tool end site."""
    names = ["base", *[f"j{i}" for i in range(1, 8)]]
    offsets = np.zeros((8, 3))
    offsets[2:, 1] = LINK  # j1 sits on the base; each later joint one link further
    return Skeleton(
        names,
        np.arange(-1, 7),
        offsets,
        dof=["free", *["hinge"] * 7],
        axes=[None, *AXES],
        limits=[None, *[[(-LIMIT, LIMIT)]] * 7],
        end_sites=[("tool", 7, (0.0, LINK + TOOL, 0.0))],
        name="chain7",
    )


def chain_posture(sk: Skeleton, angles: np.ndarray) -> Posture:
    q = np.zeros((8, 4))
    q[0, 0] = 1.0
    q[1:] = quat_from_axis_angle(AXES, angles)
    return Posture(sk, q, np.zeros(3))


def timed(fn, n):
    out, ts = [], []
    for i in range(n):
        t0 = time.perf_counter()
        out.append(fn(i))
        ts.append(time.perf_counter() - t0)
    return out, np.array(ts)


def row(name, ts, its, errs, conv, limit_ms):
    med = 1e3 * np.median(ts)
    ok = "" if limit_ms is None else ("ok" if med < limit_ms else "SLOW")
    lim = "" if limit_ms is None else f"{limit_ms:g}"
    it = "n/a" if its is None else f"{np.median(its):.0f}"
    print(
        f"{name:<34} {med:8.3f} {1e3 * ts.max():8.3f} {it:>6} {1e3 * max(errs):9.4f}"
        f" {100 * np.mean(conv):6.0f}% {lim:>6} {ok}"
    )


def header(title):
    print(f"\n{title}")
    print(
        f"{'':<34} {'med ms':>8} {'max ms':>8} {'iters':>6} {'err mm':>9} {'conv':>7} {'limit':>6}"
    )


def bench_chain(n: int, peers: bool) -> None:
    sk = chain_skeleton()
    rng = np.random.default_rng(0)
    angles = rng.uniform(-LIMIT, LIMIT, size=(n, 7))
    targets = np.array([chain_posture(sk, a).end_site_positions()[0] for a in angles])
    rest = Posture.rest(sk)
    header(f"7-joint chain, {n} targets to 1 mm (reach {6 * LINK + LINK + TOOL:.2f} m)")
    for method in ("ccd", "dls", "fabrik", "pinv", "jacobian_transpose"):
        solver = ik.Solver(sk, ["tool"], method=method, tolerance=1e-3)
        solver.solve(rest, {"tool": targets[0]})  # compile / load the kernels
        res, ts = timed(lambda i, s=solver: s.solve(rest, {"tool": targets[i]}), n)
        limit = 1.0 if method in ("ccd", "dls", "fabrik") else None
        its, errs, conv = ([r.iterations for r in res], [r.error for r in res],
                           [r.converged for r in res])  # fmt: skip
        row(f"{method} (Solver)", ts, its, errs, conv, limit)
        res, ts = timed(
            lambda i, m=method: ik.solve(rest, {"tool": targets[i]}, method=m, tolerance=1e-3), n
        )
        row(f"{method} (ik.solve)", ts, [r.iterations for r in res], [r.error for r in res],
            [r.converged for r in res], None)  # fmt: skip
    if not peers:
        return
    try:
        from ikpy.chain import Chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        print("ikpy                               not installed (pip install ikpy)")
        return
    links = [OriginLink()]
    for i in range(7):
        links.append(
            URDFLink(
                name=f"j{i + 1}",
                origin_translation=sk.offsets[i + 1],
                origin_orientation=[0, 0, 0],
                rotation=AXES[i],
                bounds=(-LIMIT, LIMIT),
            )
        )
    links.append(
        URDFLink(
            name="tool",
            origin_translation=[0, LINK + TOOL, 0],
            origin_orientation=[0, 0, 0],
            joint_type="fixed",
        )
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain(links, active_links_mask=[False, *[True] * 7, False])
        start = np.zeros(len(links))
        # check: ikpy's forward kinematics of the same angles reaches the same tool point
        fk = chain.forward_kinematics([0, *angles[0], 0])[:3, 3]
        assert np.allclose(fk, targets[0], atol=1e-9), (fk, targets[0])
        sol, ts = timed(lambda i: chain.inverse_kinematics(targets[i], initial_position=start), n)
    errs = [
        np.linalg.norm(chain.forward_kinematics(s)[:3, 3] - t)
        for s, t in zip(sol, targets, strict=True)
    ]
    row("ikpy 4 (scipy L-BFGS-B)", ts, None, errs, [e <= 1e-3 for e in errs], None)


def random_humanoid(sk: Skeleton, rng) -> Posture:
    q = np.zeros((len(sk), 4))
    q[:, 0] = 1.0
    for j in sk.joints[1:]:
        if j.dof == "hinge":
            th = rng.uniform(*j.limits[0])
            q[j.index] = quat_from_axis_angle(j.axis, th)
        elif j.limits is not None:
            q[j.index] = euler_to_quat(
                rng.uniform(j.limits[:, 0], j.limits[:, 1]), j.rotation_order
            )
        else:
            v = rng.normal(size=4)
            q[j.index] = v / np.linalg.norm(v)
    return Posture(sk, q, sk.offsets[0])


def bench_body(n: int) -> None:
    sk = load_default().skeleton
    rng = np.random.default_rng(1)
    eff = ("left_hand", "right_hand", "left_foot", "right_foot")
    idx = [sk.index(e) for e in eff]
    goals = [random_humanoid(sk, rng).joint_positions()[idx] for _ in range(n)]
    rest = Posture.rest(sk)
    header(f"humanoid, 4 effectors (wrists, ankles), {n} targets, tolerance 1e-4 x height")
    for method in ("dls", "pinv", "ccd", "fabrik"):
        solver = ik.Solver(sk, eff, method=method)
        solver.solve(rest, dict(zip(eff, goals[0], strict=True)))
        res, ts = timed(lambda i, s=solver: s.solve(rest, dict(zip(eff, goals[i], strict=True))), n)
        row(f"{method} (Solver)", ts, [r.iterations for r in res], [r.error for r in res],
            [r.converged for r in res], 5.0 if method == "dls" else None)  # fmt: skip


def bench_legs() -> None:
    data = load_default()
    walk = data.motion("walk", fps=30)
    reps = int(np.ceil(10_000 / walk.num_frames))
    rot = np.tile(walk.rotations, (reps, 1, 1))[:10_000]
    root = np.tile(walk.root_positions, (reps, 1))[:10_000]
    motion = Motion(walk.skeleton, rot, root, walk.frame_time, name="walk x10000")
    jp = motion.joint_positions()
    sk = motion.skeleton
    tg = {e: jp[:, sk.index(e)] + [0.0, 0.03, 0.0] for e in ("left_foot", "right_foot")}
    ik.solve_motion(motion[:10], {e: v[:10] for e, v in tg.items()}, method="analytic")
    ts, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        out = ik.solve_motion(motion, tg, method="analytic")
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    got = out.joint_positions()
    err = max(np.abs(got[:, sk.index(e)] - tg[e]).max() for e in tg)
    header("analytic legs, 10,000 frames (2 effectors), whole motion")
    row("analytic solve_motion", np.array(ts), [1], [err], [err < 1e-6], 50.0)
    row("  same, CPU time of the process", np.array(cpu), [1], [err], [err < 1e-6], 50.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=50)
    ap.add_argument("--no-peers", action="store_true")
    args = ap.parse_args()
    bench_chain(args.targets, not args.no_peers)
    bench_body(args.targets)
    bench_legs()


if __name__ == "__main__":
    main()
