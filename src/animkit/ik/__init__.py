"""Inverse kinematics: CCD, Jacobian methods (transpose, pseudo-inverse, damped least squares),
FABRIK and analytic two-bone limbs, with several effectors, hinges and joint limits.

``solve(posture, targets, method=...)`` solves one posture, ``solve_motion(motion, targets)``
every frame of a motion, :class:`Solver` prepares a problem once for interactive use. One module
per method (:mod:`~animkit.ik.ccd`, :mod:`~animkit.ik.jacobian`, :mod:`~animkit.ik.fabrik`,
:mod:`~animkit.ik.analytic`); :mod:`~animkit.ik.problem` builds the problem shared by all of
them from :meth:`Skeleton.chain <animkit.Skeleton.chain>` and the joints' DOF and limits.
"""

from __future__ import annotations

from .problem import IKError
from .solve import DEFAULT_ITERATIONS, METHODS, IKResult, Solver, solve, solve_motion


def warm_up() -> None:
    """Compile every method's kernels now (numba compiles on first use, then keeps them on
    disk): one small solve per method on the built-in humanoid. Interactive programs call it
    in a background thread at start so that the first drag does not wait for the compiler."""
    from ..data import humanoid_skeleton
    from ..motion import Posture

    sk = humanoid_skeleton()
    rest = Posture.rest(sk)
    target = rest.joint_positions()[sk.index("left_hand")] + [0.0, -0.1, 0.05]
    for method in METHODS:
        solve(rest, {"left_hand": target}, method=method, max_iterations=3)


__all__ = [
    "DEFAULT_ITERATIONS",
    "METHODS",
    "IKError",
    "IKResult",
    "Solver",
    "solve",
    "solve_motion",
    "warm_up",
]
