"""The built-in humanoid skeleton: 21 joints with anatomical names, metres, Y-up, facing +Z,
rest pose a T-pose (arms along +-X, palms down).

Joint axes in the rest pose are the world axes. Flexion directions, for authoring poses:

* hips and shoulders (after the arm is lowered) flex forward with a *negative* rotation about
  X, the spine, neck and head bend forward with a *positive* one (they point up, the limbs
  down); knees flex with a *positive* rotation about X (hinge);
* elbows are hinges about the vertical axis in the rest pose (``-Y`` on the left, ``+Y`` on the
  right) so a positive angle bends the forearm forward;
* ankles dorsiflex (toes up) with a negative rotation about X.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import Skeleton

__all__ = ["HUMANOID_JOINTS", "humanoid_skeleton"]

# name, parent, offset (m), dof, hinge axis, limits (deg): about X, Y, Z for ball joints (stored
# in the joints' ZXY rotation order by humanoid_skeleton), about the axis for hinges
_D = np.deg2rad
_XYZ_TO_ZXY = [2, 0, 1]


def _limits(lim) -> np.ndarray | None:
    if lim is None:
        return None
    a = _D(np.array(lim, dtype=float))
    return a[_XYZ_TO_ZXY] if len(a) == 3 else a


HUMANOID_JOINTS: tuple[tuple, ...] = (
    ("pelvis", None, (0.0, 0.95, 0.0), "free", None, None),
    ("spine", "pelvis", (0.0, 0.10, -0.01), "ball", None, ((-40, 30), (-35, 35), (-30, 30))),
    ("chest", "spine", (0.0, 0.15, 0.0), "ball", None, ((-30, 20), (-30, 30), (-25, 25))),
    ("neck", "chest", (0.0, 0.22, 0.0), "ball", None, ((-45, 40), (-70, 70), (-40, 40))),
    ("head", "neck", (0.0, 0.10, 0.02), "ball", None, ((-30, 30), (-40, 40), (-30, 30))),
    ("left_clavicle", "chest", (0.03, 0.19, 0.02), "ball", None, ((-15, 15), (-20, 20), (-10, 30))),
    ("left_upper_arm", "left_clavicle", (0.15, 0.0, -0.02), "ball", None, None),
    ("left_forearm", "left_upper_arm", (0.28, 0.0, 0.0), "hinge", (0.0, -1.0, 0.0), ((0, 150),)),
    (
        "left_hand",
        "left_forearm",
        (0.25, 0.0, 0.0),
        "ball",
        None,
        ((-70, 70), (-30, 30), (-80, 80)),
    ),
    (
        "right_clavicle",
        "chest",
        (-0.03, 0.19, 0.02),
        "ball",
        None,
        ((-15, 15), (-20, 20), (-30, 10)),
    ),
    ("right_upper_arm", "right_clavicle", (-0.15, 0.0, -0.02), "ball", None, None),
    ("right_forearm", "right_upper_arm", (-0.28, 0.0, 0.0), "hinge", (0.0, 1.0, 0.0), ((0, 150),)),
    (
        "right_hand",
        "right_forearm",
        (-0.25, 0.0, 0.0),
        "ball",
        None,
        ((-70, 70), (-30, 30), (-80, 80)),
    ),
    ("left_thigh", "pelvis", (0.09, -0.05, 0.0), "ball", None, ((-120, 30), (-45, 45), (-30, 45))),
    ("left_shin", "left_thigh", (0.0, -0.42, 0.0), "hinge", (1.0, 0.0, 0.0), ((0, 150),)),
    ("left_foot", "left_shin", (0.0, -0.40, 0.0), "ball", None, ((-30, 50), (-20, 20), (-25, 25))),
    ("left_toes", "left_foot", (0.0, -0.05, 0.13), "hinge", (1.0, 0.0, 0.0), ((-60, 30),)),
    (
        "right_thigh",
        "pelvis",
        (-0.09, -0.05, 0.0),
        "ball",
        None,
        ((-120, 30), (-45, 45), (-45, 30)),
    ),
    ("right_shin", "right_thigh", (0.0, -0.42, 0.0), "hinge", (1.0, 0.0, 0.0), ((0, 150),)),
    (
        "right_foot",
        "right_shin",
        (0.0, -0.40, 0.0),
        "ball",
        None,
        ((-30, 50), (-20, 20), (-25, 25)),
    ),
    ("right_toes", "right_foot", (0.0, -0.05, 0.13), "hinge", (1.0, 0.0, 0.0), ((-60, 30),)),
)

_END_SITES = (
    ("head_top", "head", (0.0, 0.18, 0.0)),
    ("left_fingertip", "left_hand", (0.18, 0.0, 0.0)),
    ("right_fingertip", "right_hand", (-0.18, 0.0, 0.0)),
    ("left_toe_tip", "left_toes", (0.0, 0.0, 0.06)),
    ("right_toe_tip", "right_toes", (0.0, 0.0, 0.06)),
)


def humanoid_skeleton() -> Skeleton:
    """A new instance of the built-in 21-joint humanoid (1.73 m tall)."""
    names = [j[0] for j in HUMANOID_JOINTS]
    index = {n: i for i, n in enumerate(names)}
    parents = [-1 if j[1] is None else index[j[1]] for j in HUMANOID_JOINTS]
    return Skeleton(
        names,
        np.array(parents),
        np.array([j[2] for j in HUMANOID_JOINTS]),
        dof=[j[3] for j in HUMANOID_JOINTS],
        axes=[j[4] for j in HUMANOID_JOINTS],
        limits=[_limits(j[5]) for j in HUMANOID_JOINTS],
        rotation_orders=["ZXY"] * len(names),
        end_sites=[(n, index[seg], off) for n, seg, off in _END_SITES],
        name="animkit_humanoid",
    )
