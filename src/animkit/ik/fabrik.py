"""FABRIK (forward and backward reaching IK, Aristidou & Lasenby 2011) on joint points.

Each iteration moves the joint points of the chains: forward, from the effectors (placed on
their targets) towards the base, each point pulled to its bone length from the point below it
(where chains meet, e.g. at the chest for both hands, the point is the centroid of what each
chain asks for); backward, from the base (fixed) out again. Joint rotations are then rebuilt
from the points, parents first: each joint turns its child points towards their new places as
its DOF and limits allow (a hinge about its axis, a joint with limits by clamped Euler angles,
a joint with several child points, such as the root with the hips and spine, by the best fit
over all of them). Forward kinematics then gives the points the next iteration starts from, so
limits feed back into the point passes. With ``move_root`` and the root as base, the root point
is free in the forward pass and the root's orientation comes from its child points.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .problem import Problem, State

__all__ = ["solve_fabrik"]


def solve_fabrik(
    problem: Problem,
    state: State,
    *,
    tolerance: float,
    max_iterations: int,
    warm: bool = False,
    points: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Solve every frame of ``state`` in place (one compiled loop over the frames); returns
    ``(F,)`` iterations, ``(F, m)`` position errors and ``(F, m)`` orientation errors.

    ``points``: optional ``(F, n + m, 3)`` buffer that receives the joint points of the last
    forward/backward pass (the problem's joints, then the effector points; world units), the
    points FABRIK itself placed before the rotations were rebuilt from them."""
    p = problem
    nf, m = state.target.shape[:2]
    it = np.zeros(nf, dtype=np.int64)
    err = np.zeros((nf, m))
    ori = np.zeros((nf, m))
    if points is None:
        points = np.empty((nf, len(p.nodes) + m, 3))
    _kernels.fabrik_solve(
        p.parent, p.kind, p.axes, p.ndof, p.lo, p.hi, p.movroot, p.mask,
        p.e_node, state.e_off, p.weights, p.o_node,
        state.t, state.q, state.params, state.target, state.active, state.o_target,
        state.o_active, tolerance, tolerance / p.length, p.length, max_iterations, warm,
        it, err, ori, points,
    )  # fmt: skip
    return it, err, ori
