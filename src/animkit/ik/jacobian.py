"""Jacobian methods: transpose, pseudo-inverse and damped least squares.

The Jacobian has one column per joint DOF in the chains (the world axis ``u`` of the DOF at
joint position ``p``: ``u x (x_e - p)`` for each effector position ``x_e``, ``u`` for each
orientation target, scaled by the chain length so both are in length units) and three for the
root's translation with ``move_root``. Each iteration solves for a step ``dq``:

* ``"jacobian_transpose"``: ``dq = a J^T e`` with Buss's step length
  ``a = <e, J J^T e> / |J J^T e|^2``;
* ``"pinv"``: ``dq = J^+ e`` (singular values below ``1e-6`` of the largest dropped);
* ``"dls"``: ``dq = J^T (J J^T + l^2 I)^-1 e`` with the damping ``l`` chosen from the smallest
  singular value (zero away from singularities, growing to 0.1 of the chain length at one,
  Maciejewski & Klein's rule), so it stays stable when the chain is stretched or folded.

Errors per step are clamped to a quarter of the chain length (Buss & Kim); a step that makes
the error worse is halved (up to six times); DOFs at a limit that the step would push further
out drop out of the Jacobian. Limits are box constraints on the joint's angles (hinges have
one, ball joints with limits their Euler angles), so every step is clamped exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _kernels
from .problem import Problem, State

__all__ = ["JACOBIAN_METHODS", "solve_jacobian"]

#: Jacobian method names and their kernel codes.
JACOBIAN_METHODS = {"jacobian_transpose": 0, "pinv": 1, "dls": 2}


def solve_jacobian(
    problem: Problem,
    state: State,
    *,
    method: str = "dls",
    tolerance: float,
    max_iterations: int,
    warm: bool = False,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Solve every frame of ``state`` in place with ``method`` (a key of
    :data:`JACOBIAN_METHODS`); returns ``(F,)`` iterations, ``(F, m)`` position errors and
    ``(F, m)`` orientation errors (radians; -1 where not given)."""
    p = problem
    nf, m = state.target.shape[:2]
    it = np.zeros(nf, dtype=np.int64)
    err = np.zeros((nf, m))
    ori = np.zeros((nf, m))
    _kernels.jacobian_solve(
        p.parent, p.kind, p.axes, p.ndof, p.lo, p.hi, p.movroot, p.mask,
        p.e_node, state.e_off, p.weights, p.o_node,
        state.t, state.q, state.params, state.target, state.active, state.o_target,
        state.o_active, JACOBIAN_METHODS[method], tolerance, tolerance / p.length, p.length,
        max_iterations, warm, it, err, ori,
    )  # fmt: skip
    return it, err, ori
