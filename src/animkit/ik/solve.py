"""The common IK API: :func:`solve` for one posture, :func:`solve_motion` for whole motions.

Interactive use (an IK app recomputing on every drag, or showing the solver step by step):
:class:`Solver` checks the skeleton side once (effectors, base, DOF, limits) and then solves
postures cheaply; ``max_iterations=1`` from the last result's posture advances one iteration at
a time, with the errors reported after each.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..body import body_root
from ..motion import Motion, Posture
from . import _kernels
from .analytic import effector_errors, solve_analytic
from .ccd import solve_ccd
from .fabrik import solve_fabrik
from .jacobian import solve_jacobian
from .problem import (
    IKError,
    Problem,
    State,
    build_problem,
    check_orientations,
    check_targets,
    make_state,
    posture_body_root,
)

__all__ = ["DEFAULT_ITERATIONS", "METHODS", "IKResult", "Solver", "solve", "solve_motion"]

#: Solver names accepted by ``method=``.
METHODS = ("ccd", "jacobian_transpose", "pinv", "dls", "fabrik", "analytic")
#: Iteration budget per method when ``max_iterations`` is not given.
DEFAULT_ITERATIONS = {
    "ccd": 500,
    "jacobian_transpose": 1000,
    "pinv": 100,
    "dls": 100,
    "fabrik": 200,
    "analytic": 1,
}


@dataclass(frozen=True, eq=False)
class IKResult:
    """The outcome of :func:`solve`.

    Attributes:
        posture: the solved posture (joints outside the chains keep their rotations).
        converged: every effector within the tolerance (and orientation targets within
            ``tolerance / chain length`` radians).
        iterations: iterations (CCD: sweeps) used; 1 for ``"analytic"``.
        errors: effector name -> distance from its target (skeleton units).
        orientation_errors: effector name -> angle to its orientation target (radians), for
            effectors with one.
        tolerance: the tolerance used (skeleton units).
        method: the method used.
        points: ``"fabrik"`` only: ``(P, 3)`` world positions of the joint points of its last
            forward/backward pass (before the rotations were rebuilt from them, so they may
            break a hinge or a limit that the posture keeps), for display; None otherwise.
        point_names: the ``P`` names of ``points``: the joints of the chains (every ancestor
            of an effector, parents first), then the effectors.
    """

    posture: Posture
    converged: bool
    iterations: int
    errors: dict[str, float]
    orientation_errors: dict[str, float] = field(default_factory=dict)
    tolerance: float = 0.0
    method: str = "dls"
    points: NDArray[np.float64] | None = None
    point_names: tuple[str, ...] = ()

    @property
    def error(self) -> float:
        """The largest effector distance."""
        return max(self.errors.values()) if self.errors else 0.0


def _check_method(method: object) -> str:
    if method not in METHODS:
        raise IKError(f"method: unknown IK method {method!r}; choose from {', '.join(METHODS)}")
    return str(method)


def _check_tolerance(tolerance: object, height: float) -> float:
    if tolerance is None:
        return 1e-4 * height
    try:
        tol = float(tolerance)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise IKError(f"tolerance: expected a positive number, got {tolerance!r}") from None
    if not np.isfinite(tol) or tol <= 0:
        raise IKError(f"tolerance: expected a positive finite number, got {tolerance!r}")
    return tol


def _check_iterations(max_iterations: object, method: str) -> int:
    if max_iterations is None:
        return DEFAULT_ITERATIONS[method]
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
        raise IKError(f"max_iterations: expected a whole number, got {max_iterations!r}")
    if max_iterations < 0:
        raise IKError(f"max_iterations: must be >= 0, got {max_iterations}")
    return int(max_iterations)


def _check_pole(pole: Any, names: tuple[str, ...], frames: int | None) -> NDArray | None:
    if pole is None:
        return None
    nf = 1 if frames is None else frames
    shape = (3,) if frames is None else (frames, 3)
    if not isinstance(pole, Mapping):
        if len(names) != 1:
            raise IKError("pole: with several effectors give a mapping effector -> pole point")
        pole = {names[0]: pole}
    out = np.full((nf, len(names), 3), np.nan)
    for key, val in pole.items():
        if key not in names:
            raise IKError(f"pole: {key!r} is not one of the effectors in targets {list(names)}")
        try:
            v = np.asarray(val, dtype=np.float64)
        except (TypeError, ValueError):
            raise IKError(f"pole[{key!r}]: expected numbers of shape {shape}") from None
        if frames is not None and v.shape == (3,):
            v = np.broadcast_to(v, (frames, 3))
        if v.shape != shape:
            raise IKError(f"pole[{key!r}]: expected shape {shape} or (3,), got {v.shape}")
        if np.any(np.isinf(v)) or (frames is None and not np.all(np.isfinite(v))):
            raise IKError(f"pole[{key!r}]: must be finite")
        out[:, names.index(key)] = v.reshape(nf, 3)
    return out


def _unbend_hinges(problem: Problem, state: State) -> None:
    """Move hinges that sit on a limit (a straight knee or elbow) a little inside their range.

    A straight limb at its limit is a saddle for every iterative method: bending the hinge
    moves the end sideways, so the first-order gain is zero while the limit blocks one of the
    two directions, and the solver settles for the straight limb. 0.1 radians (or a quarter of
    a narrower range) inside the limit removes the saddle.
    """
    for k in np.nonzero(problem.kind == 1)[0]:
        lo, hi = problem.lo[k, 0], problem.hi[k, 0]
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
            continue
        d = min(0.1, 0.25 * (hi - lo))
        th = state.params[:, k, 0]
        state.params[:, k, 0] = np.where(
            th <= lo + 1e-9, lo + d, np.where(th >= hi - 1e-9, hi - d, th)
        )


def _bend_to_distance(problem: Problem, state: State, todo: NDArray) -> bool:
    """Set each chain hinge (elbow, knee) so that its parent joint is as far from the effector
    as from the target (the law of cosines of the analytic solver, here on the current
    posture). Returns whether anything changed.

    A limb pinned straight at its hinge limit is a local minimum for the gradient-like methods
    (the bend that would help needs the other sign); this puts the hinge in the right basin
    before a second run.
    """
    from ..rotations import quat_between, quat_conjugate, quat_mul
    from .analytic import _qrot, node_frames
    from .problem import params_from_quats, quats_from_params

    changed = False
    for e in range(problem.num_effectors):
        if not np.any(todo[:, e]):
            continue
        for k in np.nonzero((problem.kind == 1) & problem.mask[e])[0]:
            a = int(problem.parent[k])
            if a < 0 or not problem.mask[e, a] or problem.kind[a] == 0:
                continue
            wq, wp = node_frames(problem, state)
            s = int(problem.e_node[e])
            pe = wp[:, s] + _qrot(wq[:, s], state.e_off[:, e])
            wk = wq[:, k]
            v = _qrot(wk * np.array([1.0, -1, -1, -1]), pe - wp[:, k])  # in k's frame
            th0 = state.params[:, k, 0]
            ax = problem.axes[k, 0]
            # v rotated back by the current hinge angle: the point in the unrotated frame
            v = _qrot(
                np.concatenate([np.cos(th0 / 2)[:, None], np.sin(th0 / 2)[:, None] * ax], -1), v
            )
            u = state.t[:, k]
            d2 = np.sum((state.target[:, e] - wp[:, a]) ** 2, -1)
            va = v @ ax
            pp = np.sum(u * (v - va[:, None] * ax), -1)
            qq = np.sum(u * np.cross(ax, v), -1)
            kk = 0.5 * (d2 - np.sum(u * u, -1) - np.sum(v * v, -1)) - (u @ ax) * va
            rho = np.hypot(pp, qq)
            c = np.clip(kk / np.where(rho > 1e-300, rho, 1.0), -1.0, 1.0)
            phi0 = np.arctan2(qq, pp)
            lo, hi = problem.lo[k, 0], problem.hi[k, 0]
            best, miss = th0, np.abs(pp * np.cos(th0) + qq * np.sin(th0) - kk)
            for sgn in (1.0, -1.0):
                th = np.clip((phi0 + sgn * np.arccos(c) + np.pi) % (2 * np.pi) - np.pi, lo, hi)
                m = np.abs(pp * np.cos(th) + qq * np.sin(th) - kk)
                take = (m < miss - 1e-12) & todo[:, e]
                best = np.where(take, th, best)
                miss = np.where(take, m, miss)
            if np.any(best != th0):
                changed = True
                state.params[:, k, 0] = best
                _kernels.apply_params(
                    problem.kind, problem.axes, problem.ndof, state.params, state.q
                )
                # and aim the parent joint's line to the effector at the target
                wq, wp = node_frames(problem, state)
                pe = wp[:, s] + _qrot(wq[:, s], state.e_off[:, e])
                turn = quat_between(pe - wp[:, a], state.target[:, e] - wp[:, a])
                pa = int(problem.parent[a])
                wpa = wq[:, pa] if pa >= 0 else np.array([[1.0, 0, 0, 0]])
                qa = quat_mul(quat_conjugate(wpa), quat_mul(turn, wq[:, a]))
                qa = np.where(todo[:, e : e + 1], qa, state.q[:, a])
                kd = int(problem.kind[a])
                if kd == 2:
                    args = (kd, int(problem.ndof[a]), problem.axes[a])
                    state.params[:, a] = params_from_quats(
                        qa, *args, problem.lo[a], problem.hi[a], problem.orders[a]
                    )
                    state.q[:, a] = quats_from_params(state.params[:, a], *args)
                else:
                    state.q[:, a] = qa
    return changed


def _run(
    problem: Problem,
    state: State,
    method: str,
    tol: float,
    max_iter: int,
    warm: bool,
    pole: NDArray | None,
    unbend: bool = True,
    points: NDArray | None = None,
) -> tuple[NDArray, NDArray, NDArray]:
    if method != "analytic":
        if unbend:
            _unbend_hinges(problem, state)
        _kernels.apply_params(problem.kind, problem.axes, problem.ndof, state.params, state.q)
    else:
        err = solve_analytic(problem, state, pole) if max_iter > 0 else None
        if err is None or np.any(state.o_active):
            err, ori = effector_errors(problem, state)
        else:
            ori = np.full(err.shape, -1.0)
        return np.full(state.q.shape[0], min(max_iter, 1)), err, ori
    kw = dict(tolerance=tol, max_iterations=max_iter, warm=warm)
    if method == "ccd":
        return solve_ccd(problem, state, **kw)
    if method == "fabrik":
        return solve_fabrik(problem, state, points=points, **kw)
    return solve_jacobian(problem, state, method=method, **kw)


def _reached(problem: Problem, err: NDArray, ori: NDArray, tol: float) -> bool:
    return bool(np.all(err[0] <= tol) and np.all(ori[0] * problem.length <= tol))


def _frames_reached(problem: Problem, err: NDArray, ori: NDArray, tol: float) -> NDArray:
    return np.all(err <= tol, axis=-1) & np.all(ori * problem.length <= tol, axis=-1)


def _score(err: NDArray, ori: NDArray, problem: Problem) -> NDArray:
    """(F,) summed position and (length-scaled) orientation errors."""
    return np.sum(np.maximum(err, 0.0), -1) + problem.length * np.sum(np.maximum(ori, 0.0), -1)


def _new_points(problem: Problem, nf: int, method: str) -> NDArray | None:
    return (
        np.zeros((nf, len(problem.nodes) + problem.num_effectors, 3))
        if method == "fabrik"
        else None
    )


def _retry(problem, state, it, err, ori, method, tol, max_iter, pole, points=None):
    """Frames that did not converge (a straight limb on its hinge limit is the usual reason):
    bend the hinges to the target distance, aim the limbs, run again from there and keep
    whichever of the two results is closer. Works on ``state`` in place."""
    if method == "analytic" or max_iter <= 1:
        return it, err, ori
    bad = np.nonzero(~_frames_reached(problem, err, ori, tol))[0]
    if bad.size == 0:
        return it, err, ori
    sub = State(**{k: np.ascontiguousarray(v[bad]) for k, v in vars(state).items()})
    todo = err[bad] > tol
    if not _bend_to_distance(problem, sub, todo):
        return it, err, ori
    pts = _new_points(problem, bad.size, method)
    it2, err2, ori2 = _run(problem, sub, method, tol, max_iter, False, pole, False, pts)
    better = _score(err2, ori2, problem) < _score(err[bad], ori[bad], problem)
    take = bad[better]
    if points is not None and pts is not None:
        points[take] = pts[better]
    for k, v in vars(state).items():
        v[take] = getattr(sub, k)[better]
    it, err, ori = it.copy(), err.copy(), ori.copy()
    it[bad] += it2
    err[take], ori[take] = err2[better], ori2[better]
    return it, err, ori


#: Perturbed restarts tried for a single posture that is still stuck after :func:`_retry`.
RESTARTS = 6


def _copy_state(state: State) -> State:
    return State(**{k: np.array(v) for k, v in vars(state).items()})


def _perturb(problem: Problem, state: State, rng: np.random.Generator, sigma: float) -> None:
    """Shake the chain joints of ``state`` (frame 0) in place: Euler and hinge angles by
    ``N(0, sigma)`` radians, clamped to the limits; free balls (the root's orientation with
    ``move_root`` too) by a rotation vector of the same spread. The root position stays."""
    from ..rotations import quat_from_rotvec, quat_mul

    used = problem.mask.any(axis=0)
    for k in np.nonzero(used & (problem.kind > 0))[0]:
        kd, nd = int(problem.kind[k]), int(problem.ndof[k])
        if kd in (1, 2):
            v = state.params[0, k, :nd] + rng.normal(0.0, sigma, nd)
            state.params[0, k, :nd] = np.clip(v, problem.lo[k, :nd], problem.hi[k, :nd])
        else:
            s = 0.5 * sigma if problem.parent[k] < 0 else sigma
            state.q[0, k] = quat_mul(state.q[0, k], quat_from_rotvec(rng.normal(0.0, s, 3)))


def _restart(problem, init, state, it, err, ori, method, tol, max_iter, pole, points=None):
    """A single posture still short of its targets (stuck on joint limits, a local minimum of
    the chains pulling against each other): run again from perturbed copies of the start
    (fixed seed, so results stay deterministic) and keep the best, within what is left of the
    iteration budget. Works on ``state`` in place; returns the new ``(it, err, ori)``."""
    if method == "analytic" or max_iter <= 1:
        return it, err, ori
    rng = np.random.default_rng(8)
    best = float(_score(err, ori, problem)[0])
    used = int(it[0])
    for attempt in range(RESTARTS):
        if _reached(problem, err, ori, tol) or used >= max_iter:
            break
        sub = _copy_state(init)
        _perturb(problem, sub, rng, 0.3 + 0.15 * attempt)
        pts = _new_points(problem, 1, method)
        it2, err2, ori2 = _run(problem, sub, method, tol, max_iter - used, False, pole, True, pts)
        used += int(it2[0])
        score = float(_score(err2, ori2, problem)[0])
        if score < best * (1.0 - 1e-6) - 1e-12:
            best = score
            if points is not None and pts is not None:
                points[...] = pts
            for k, v in vars(state).items():
                v[...] = getattr(sub, k)
            err, ori = err2, ori2
    return np.array([used]), err, ori


class Solver:
    """An IK problem prepared once for repeated solves (interactive dragging, stepping).

    Args:
        skeleton: the skeleton.
        effectors: effector names (joints, segments or end sites), in the order the targets
            will be given.
        method, base, weights, move_root, tolerance, max_iterations: as for :func:`solve`.
        orientations: names of the effectors that get orientation targets.
    """

    def __init__(
        self,
        skeleton: Any,
        effectors: tuple[str, ...] | list[str],
        *,
        method: str = "dls",
        base: str | int | None = None,
        orientations: tuple[str, ...] | list[str] | None = None,
        weights: Mapping[str, float] | None = None,
        move_root: bool = False,
        tolerance: float | None = None,
        max_iterations: int | None = None,
    ) -> None:
        self.method = _check_method(method)
        names = tuple(effectors)
        oris = tuple(orientations or ())
        if oris and self.method in ("ccd", "fabrik"):
            raise IKError(
                f"orientations: method={self.method!r} takes position targets only; use dls, "
                "pinv, jacobian_transpose or analytic"
            )
        self._build = dict(
            base=base, weights=weights, orientations=dict.fromkeys(oris, None), move_root=move_root
        )
        self._problems = {0: build_problem(skeleton, names, **self._build)}
        self.tolerance = _check_tolerance(tolerance, skeleton.height())
        self.max_iterations = _check_iterations(max_iterations, self.method)
        self._oris = oris

    @property
    def problem(self) -> Problem:
        """The prepared problem for postures whose body is carried by the root joint."""
        return self._problems[0]

    def _problem_for(self, posture: Posture) -> Problem:
        """The problem for ``posture``'s body root (Bandai-like skeletons: the ``Hips`` under a
        static ``joint_Root`` are the root), built once per body root."""
        p0 = self._problems[0]
        b = posture_body_root(p0.skeleton, posture.translations)
        if b not in self._problems:
            self._problems[b] = build_problem(p0.skeleton, p0.names, body=b, **self._build)
        return self._problems[b]

    def solve(
        self,
        posture: Posture,
        targets: Mapping[str, ArrayLike],
        *,
        orientations: Mapping[str, ArrayLike] | None = None,
        pole: Any = None,
        max_iterations: int | None = None,
    ) -> IKResult:
        """Solve one posture; ``targets`` (and ``orientations``) for the effectors given at
        construction."""
        if not isinstance(posture, Posture):
            raise IKError(f"posture: expected an animkit.Posture, got {type(posture).__name__}")
        p = self._problem_for(posture)
        if posture.skeleton is not p.skeleton and not posture.skeleton.is_equivalent(p.skeleton):
            raise IKError("posture: its skeleton is not the one this Solver was built for")
        if not isinstance(targets, Mapping):
            raise IKError("targets: expected a mapping effector name -> (3,) position")
        extra = set(targets) - set(p.names)
        if extra:
            raise IKError(f"targets: {sorted(extra)!r} were not given when the Solver was made")
        tg = check_targets(p.names, targets, None)
        if orientations is not None:
            bad = set(orientations) - set(self._oris)
            if bad:
                raise IKError(
                    f"orientations: {sorted(bad)!r} not declared as orientation effectors"
                )
        ot, oa = check_orientations(p.names, orientations, None)
        mi = self.max_iterations if max_iterations is None else _check_iterations(
            max_iterations, self.method
        )  # fmt: skip
        pl = _check_pole(pole, p.names, None)
        if pl is not None and self.method != "analytic":
            raise IKError(f"pole: only method='analytic' takes a pole, not {self.method!r}")
        tr = None if posture.translations is None else posture.translations[None]
        state = make_state(
            p,
            posture.rotations[None],
            posture.root_position[None],
            tr,
            tg,
            ot,
            oa,
            with_params=self.method != "analytic",
        )
        init = _copy_state(state)
        pts = _new_points(p, 1, self.method)
        tol = self.tolerance
        it, err, ori = _run(p, state, self.method, tol, mi, False, pl, True, pts)
        it, err, ori = _retry(p, state, it, err, ori, self.method, tol, mi, pl, pts)
        it, err, ori = _restart(p, init, state, it, err, ori, self.method, tol, mi, pl, pts)
        rot = np.array(posture.rotations)
        rot[p.nodes] = state.q[0]
        root = state.t[0, 0] if p.movroot and p.nodes[0] == 0 else posture.root_position
        out = Posture(p.skeleton, rot, root, posture.translations, posture.scales)
        errors = {n: float(err[0, e]) for e, n in enumerate(p.names)}
        oerr = {n: float(ori[0, e]) for e, n in enumerate(p.names) if oa[0, e]}
        ok = _reached(p, err, ori, self.tolerance)
        names = (*(p.skeleton.names[k] for k in p.nodes), *p.names)
        return IKResult(
            out, ok, int(it[0]), errors, oerr, self.tolerance, self.method,
            None if pts is None else pts[0], names if pts is not None else (),
        )  # fmt: skip


def solve(
    posture: Posture,
    targets: Mapping[str, ArrayLike],
    *,
    method: str = "dls",
    base: str | int | None = None,
    orientations: Mapping[str, ArrayLike] | None = None,
    weights: Mapping[str, float] | None = None,
    move_root: bool = False,
    tolerance: float | None = None,
    max_iterations: int | None = None,
    pole: Any = None,
) -> IKResult:
    """Inverse kinematics for one posture.

    Args:
        posture: the starting posture (its skeleton's DOF kinds and limits are obeyed).
        targets: effector -> ``(3,)`` world position. An effector is a joint or segment name
            (the joint's position) or an end-site name. Several effectors are solved together.
        method: one of :data:`METHODS`: ``"ccd"``, ``"jacobian_transpose"``, ``"pinv"``,
            ``"dls"`` (default), ``"fabrik"``, ``"analytic"`` (two-bone limbs, exact).
        base: the joint each chain starts at (default: the root); it must be an ancestor of
            every effector. Joints outside the chains keep their rotations.
        orientations: optional effector -> ``(4,)`` world quaternion (w, x, y, z) of the
            effector's segment (Jacobian methods and analytic).
        weights: optional effector -> positive weight (Jacobian methods).
        move_root: let the root's position and orientation change too (otherwise they stay;
            FABRIK moves the root only when it is the base; ``"analytic"`` never does).
        tolerance: distance (skeleton units) below which an effector counts as reached;
            default ``1e-4`` of the skeleton's height.
        max_iterations: iteration budget (default :data:`DEFAULT_ITERATIONS`); ``1`` runs one
            step, so repeated calls from the last posture show the solver step by step.
        pole: ``"analytic"`` only: a ``(3,)`` world point the knee/elbow should point to, or a
            mapping effector -> point.

    Returns:
        :class:`IKResult`. Unreachable targets give the chain stretched towards the target and
        ``converged`` False; results are never NaN and every method stops.

    Raises:
        IKError: unknown effector or method, non-finite targets, a base that is not an ancestor
            of an effector, a chain with no movable joint or zero length, bad weights.
    """
    if not isinstance(targets, Mapping):
        raise IKError("targets: expected a mapping effector name -> (3,) position")
    if not isinstance(posture, Posture):
        raise IKError(f"posture: expected an animkit.Posture, got {type(posture).__name__}")
    if orientations is not None and not isinstance(orientations, Mapping):
        raise IKError("orientations: expected a mapping effector name -> (4,) quaternion")
    solver = Solver(
        posture.skeleton,
        tuple(targets),
        method=method,
        base=base,
        orientations=tuple(orientations or ()),
        weights=weights,
        move_root=move_root,
        tolerance=tolerance,
        max_iterations=max_iterations,
    )
    return solver.solve(posture, targets, orientations=orientations, pole=pole)


def solve_motion(
    motion: Motion,
    targets: Mapping[str, ArrayLike],
    *,
    method: str = "dls",
    base: str | int | None = None,
    orientations: Mapping[str, ArrayLike] | None = None,
    weights: Mapping[str, float] | None = None,
    move_root: bool = False,
    tolerance: float | None = None,
    max_iterations: int | None = None,
    pole: Any = None,
) -> Motion:
    """Inverse kinematics for every frame of a motion.

    ``targets`` maps effector -> ``(F, 3)`` positions, a NaN row leaving the effector free in
    that frame (its chain keeps the motion's rotations there); ``orientations`` likewise
    ``(F, 4)``; ``pole`` ``(3,)`` or ``(F, 3)`` per effector. Other arguments as :func:`solve`.
    ``"analytic"`` and ``"fabrik"`` solve all frames in one pass (numpy over frames, one
    compiled loop); the iterative methods start each frame from the previous frame's solution
    (warm start), so the redundant joints do not pop between frames. Returns a new
    :class:`~animkit.Motion` (same frame time, name and translations).
    """
    if not isinstance(motion, Motion):
        raise IKError(f"motion: expected an animkit.Motion, got {type(motion).__name__}")
    if not isinstance(targets, Mapping):
        raise IKError("targets: expected a mapping effector name -> (frames, 3) positions")
    if orientations is not None and not isinstance(orientations, Mapping):
        raise IKError("orientations: expected a mapping effector name -> (frames, 4)")
    method = _check_method(method)
    names = tuple(targets)
    if orientations and method in ("ccd", "fabrik"):
        raise IKError(f"orientations: method={method!r} takes position targets only")
    sk = motion.skeleton
    p = build_problem(
        sk,
        names,
        base=base,
        weights=weights,
        orientations=orientations,
        move_root=move_root,
        body=body_root(motion),
    )
    nf = motion.num_frames
    tg = check_targets(names, targets, nf)
    ot, oa = check_orientations(names, orientations, nf)
    tol = _check_tolerance(tolerance, sk.height())
    mi = _check_iterations(max_iterations, method)
    pl = _check_pole(pole, names, nf)
    if pl is not None and method != "analytic":
        raise IKError(f"pole: only method='analytic' takes a pole, not {method!r}")
    state = make_state(
        p,
        motion.rotations,
        motion.root_positions,
        motion.translations,
        tg,
        ot,
        oa,
        with_params=method != "analytic",
    )
    it, err, ori = _run(p, state, method, tol, mi, True, pl)
    _retry(p, state, it, err, ori, method, tol, mi, pl)
    # a joint changes only in frames where one of the effectors it serves is constrained
    served = (state.active[:, :, None] & p.mask[None]).any(axis=1)  # (F, n)
    rot = np.array(motion.rotations)
    rot[:, p.nodes] = np.where(served[..., None], state.q, rot[:, p.nodes])
    root = np.array(motion.root_positions)
    if p.movroot and p.nodes[0] == 0:
        root = np.where(served[:, :1], state.t[:, 0], root)
    return motion.replace(rotations=rot, root_positions=root)
