"""Cyclic coordinate descent (the course's method).

For each effector, the joints from the effector towards the base are visited in turn; each is
rotated to bring the effector onto the line from the joint to the target (a ball joint by the
shortest rotation, a hinge about its axis only, a joint with limits one Euler angle at a time,
clamped). Sweeps repeat until the error is below the tolerance, stops improving, or the
iteration budget is spent. Several effectors are visited one after the other in each sweep.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .problem import Problem, State

__all__ = ["solve_ccd"]


def solve_ccd(
    problem: Problem, state: State, *, tolerance: float, max_iterations: int, warm: bool = False
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Solve every frame of ``state`` in place; returns ``(F,)`` sweeps, ``(F, m)`` position
    errors and ``(F, m)`` orientation errors (-1 where an effector is free)."""
    p = problem
    nf, m = state.target.shape[:2]
    it = np.zeros(nf, dtype=np.int64)
    err = np.zeros((nf, m))
    ori = np.zeros((nf, m))
    _kernels.ccd_solve(
        p.parent, p.kind, p.axes, p.ndof, p.lo, p.hi, p.movroot, p.mask,
        p.e_node, state.e_off, p.weights, p.o_node,
        state.t, state.q, state.params, state.target, state.active, state.o_target,
        state.o_active, tolerance, tolerance / p.length, p.length, max_iterations, warm,
        it, err, ori,
    )  # fmt: skip
    return it, err, ori
