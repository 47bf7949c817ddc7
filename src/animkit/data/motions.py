"""Keyframed motions for the built-in humanoid, authored here as key poses.

A pose is a mapping from joint name to a rotation, written in degrees as

* a number: the angle of a hinge joint about its axis;
* an ``(x, y, z)`` tuple: intrinsic XYZ Euler angles, ``R = Rx @ Ry @ Rz`` (so the Z turn acts
  on the rest pose first: for an arm, lower it about Z, then swing it about X);
* a ``(order, a, b, c)`` tuple: intrinsic Euler angles in another order;

plus the root position under the key ``"root"``. Joints a pose leaves out keep their rest
rotation. See :mod:`animkit.data.humanoid` for which sign flexes which joint.

Motions: ``walk`` (a 1.1 s gait cycle, 8 keys per cycle, two cycles), ``run`` (0.72 s cycle),
``idle`` (4 s of breathing and weight shift), ``wave`` (3 s, right-arm keys on their own, denser
key times), ``jump`` (a two-footed jump in place), ``punch`` (1.5 s: a right cross from a boxing
guard, the fist furthest forward at 0.80 s, the course's motion-warping example).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from ..motion import KeyframeMotion
from ..rotations import euler_to_quat, quat_from_axis_angle, quat_identity
from ..skeleton import Skeleton

__all__ = ["MOTION_NAMES", "keyframe_motion", "pose_arrays"]

Pose = Mapping[str, object]


def _rotation(skeleton: Skeleton, joint: str, value: object) -> np.ndarray:
    j = skeleton.joint(joint)
    if isinstance(value, (int, float)):
        if j.axis is None:
            raise ValueError(f"{joint} is not a hinge; give three angles")
        return quat_from_axis_angle(j.axis, np.deg2rad(float(value)))
    if isinstance(value, tuple) and len(value) == 4 and isinstance(value[0], str):
        return euler_to_quat(value[1:], value[0], degrees=True)
    return euler_to_quat(np.asarray(value, dtype=float), "XYZ", degrees=True)


def pose_arrays(skeleton: Skeleton, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """``(rotations (J, 4), root_position (3,))`` of an authored pose."""
    rot = quat_identity(len(skeleton))
    for name, value in pose.items():
        if name == "root":
            continue
        rot[skeleton.index(name)] = _rotation(skeleton, name, value)
    root = np.asarray(pose.get("root", skeleton.offsets[0]), dtype=float)
    return rot, root


def _keys(skeleton: Skeleton, times, poses, name: str) -> KeyframeMotion:
    rots, roots = zip(*(pose_arrays(skeleton, p) for p in poses), strict=True)
    return KeyframeMotion(skeleton, np.asarray(times), np.stack(rots), np.stack(roots), name=name)


# ------------------------------------------------------------------------------ gait


def _gait_tables(run: bool):
    """Sagittal angles (degrees) of the left leg over the cycle, at 0, 1/8, ..., 7/8."""
    if run:
        hip = np.array([35, 25, 5, -15, -20, 10, 40, 45])
        knee = np.array([20, 40, 25, 20, 60, 100, 90, 40])
        ankle = np.array([-5, 10, 5, -20, -20, 0, 5, 0])
        toes = np.array([0, 0, 10, 30, 0, 0, 0, 0])
    else:
        hip = np.array([28, 22, 10, 0, -10, -5, 15, 27])
        knee = np.array([5, 15, 8, 5, 12, 40, 60, 25])
        ankle = np.array([0, -5, 5, 10, 5, -15, -5, 0])
        toes = np.array([0, 0, 0, 10, 25, 0, 0, 0])
    return hip, knee, ankle, toes


def _gait(skeleton: Skeleton, period: float, stride: float, run: bool, cycles: int, name: str):
    hip, knee, ankle, toes = _gait_tables(run)
    n = len(hip)
    times, poses = [], []
    for k in range(cycles * n + 1):
        p = k % n
        q = (p + n // 2) % n  # right leg is half a cycle later
        phase = p / n
        t = k * period / n
        bob = 0.018 if not run else 0.04
        base = 0.935 if not run else 0.90
        y = base + bob * 0.5 * (1 - np.cos(4 * np.pi * phase))
        if run:
            y = base + bob * 0.5 * (1 + np.cos(4 * np.pi * (phase - 0.125)))
        yaw = -4.0 * np.cos(2 * np.pi * phase)
        roll = 2.5 * np.sin(4 * np.pi * phase)
        lean = 4.0 if not run else 12.0  # forward trunk lean (+X tilts the spine forward)
        swing_l = 0.6 * hip[q]  # left arm moves with the right leg
        swing_r = 0.6 * hip[p]
        elbow_base = 15.0 if not run else 75.0
        poses.append(
            {
                "root": (0.0, y, stride * t / period),
                "pelvis": (lean * 0.3, yaw, roll),
                "spine": (lean * 0.5, -0.5 * yaw, -0.5 * roll),
                "chest": (lean * 0.4, -0.8 * yaw, -0.3 * roll),
                "neck": (-lean * 0.5, 0.6 * yaw, 0.3 * roll),
                "head": (-lean * 0.4, 0.4 * yaw, 0.2 * roll),
                "left_upper_arm": (-swing_l, 0.0, -78.0 if not run else -70.0),
                "right_upper_arm": (-swing_r, 0.0, 78.0 if not run else 70.0),
                "left_forearm": elbow_base + 0.4 * max(swing_l, 0.0),
                "right_forearm": elbow_base + 0.4 * max(swing_r, 0.0),
                "left_hand": (0.0, 0.0, -10.0),
                "right_hand": (0.0, 0.0, 10.0),
                "left_thigh": (-hip[p], -2.0, 1.0),
                "left_shin": float(knee[p]),
                "left_foot": (-ankle[p], 0.0, 0.0),
                "left_toes": float(-toes[p]),
                "right_thigh": (-hip[q], 2.0, -1.0),
                "right_shin": float(knee[q]),
                "right_foot": (-ankle[q], 0.0, 0.0),
                "right_toes": float(-toes[q]),
            }
        )
        times.append(t)
    return _keys(skeleton, times, poses, name)


def _walk(skeleton: Skeleton) -> KeyframeMotion:
    return _gait(skeleton, period=1.1, stride=1.35, run=False, cycles=2, name="walk")


def _run(skeleton: Skeleton) -> KeyframeMotion:
    return _gait(skeleton, period=0.72, stride=2.3, run=True, cycles=3, name="run")


# ------------------------------------------------------------------------------ idle


def _idle_pose(t: float) -> dict:
    sway = np.sin(2 * np.pi * t / 4.0)
    breath = np.sin(2 * np.pi * t / 2.0)
    return {
        "root": (0.015 * sway, 0.945 - 0.004 * abs(sway), 0.0),
        "pelvis": (0.0, 2.0 * sway, -1.5 * sway),
        "spine": (-1.0 - 0.8 * breath, -1.0 * sway, 1.0 * sway),
        "chest": (-0.5 - 1.2 * breath, -1.0 * sway, 0.5 * sway),
        "neck": (2.0, 0.0, 0.0),
        "head": (1.0 + 1.0 * breath, 8.0 * np.sin(2 * np.pi * t / 4.0 + 0.7), 0.0),
        "left_clavicle": (0.0, 0.0, 1.5 * breath),
        "right_clavicle": (0.0, 0.0, -1.5 * breath),
        "left_upper_arm": (2.0, 0.0, -80.0 - 1.0 * breath),
        "right_upper_arm": (2.0, 0.0, 80.0 + 1.0 * breath),
        "left_forearm": 14.0 + 2.0 * breath,
        "right_forearm": 14.0 + 2.0 * breath,
        "left_hand": (0.0, 0.0, -8.0),
        "right_hand": (0.0, 0.0, 8.0),
        "left_thigh": (-1.0, -3.0, 2.0 + 1.5 * sway),
        "right_thigh": (-1.0, 3.0, -2.0 + 1.5 * sway),
        "left_shin": 3.0 + 2.0 * max(sway, 0.0),
        "right_shin": 3.0 + 2.0 * max(-sway, 0.0),
        "left_foot": (-2.0, 0.0, -2.0 - 1.5 * sway),
        "right_foot": (-2.0, 0.0, 2.0 - 1.5 * sway),
    }


def _idle(skeleton: Skeleton) -> KeyframeMotion:
    times = np.arange(0.0, 4.0 + 1e-9, 0.5)
    return _keys(skeleton, times, [_idle_pose(t) for t in times], "idle")


# ------------------------------------------------------------------------------ wave


def _wave(skeleton: Skeleton) -> KeyframeMotion:
    """Body keys every 0.75 s from the idle; right-arm keys on their own, denser times."""
    body_times = np.arange(0.0, 3.0 + 1e-9, 0.75)
    body = [_idle_pose(t) for t in body_times]
    for p in body:
        for k in ("right_upper_arm", "right_forearm", "right_hand", "right_clavicle"):
            p.pop(k)
        p["head"] = (-2.0, -12.0, 3.0)  # look towards the waving hand
    km = _keys(skeleton, body_times, body, "wave")
    # right arm: raise (0 .. 0.6 s), wave (0.6 .. 2.4 s), lower (2.4 .. 3 s)
    rest_arm = {
        "right_clavicle": (0.0, 0.0, 0.0),
        "right_upper_arm": (2.0, 0.0, 80.0),
        "right_forearm": 14.0,
        "right_hand": (0.0, 0.0, 8.0),
    }

    def raised(elbow: float, hand: float) -> dict:
        return {
            "right_clavicle": (0.0, 0.0, -8.0),
            "right_upper_arm": ("ZXY", -20.0, -90.0, -15.0),
            "right_forearm": elbow,
            "right_hand": (0.0, 0.0, hand),
        }

    arm_times = [0.0, 0.3, 0.6]
    arm_poses = [
        rest_arm,
        {
            "right_clavicle": (0.0, 0.0, -4.0),
            "right_upper_arm": ("ZXY", 20.0, -50.0, -5.0),
            "right_forearm": 60.0,
            "right_hand": (0.0, 0.0, 0.0),
        },
        raised(95.0, 0.0),
    ]
    t = 0.6
    flip = True
    while t < 2.4 - 1e-9:
        t = round(t + 0.2, 6)
        arm_poses.append(raised(70.0 if flip else 110.0, 15.0 if flip else -15.0))
        arm_times.append(t)
        flip = not flip
    arm_times += [2.7, 3.0]
    arm_poses += [arm_poses[1], rest_arm]
    tracks = {
        j: (np.array(arm_times), np.stack([_rotation(skeleton, j, p[j]) for p in arm_poses]))
        for j in rest_arm
    }
    for i, tr in enumerate(km.rotation_tracks):
        nm = skeleton.names[i]
        if nm not in tracks:
            tracks[nm] = (tr.times, tr.values)
    return KeyframeMotion.from_tracks(
        skeleton, tracks, (km.root_track.times, km.root_track.values), name="wave"
    )


# ------------------------------------------------------------------------------ jump


def _crouch(depth: float) -> dict:
    """Both legs bent by ``depth`` in [0, 1]; feet stay under the hips."""
    hip = 70.0 * depth
    knee = 120.0 * depth
    ankle = knee - hip  # keeps the shin-foot angle so the sole stays flat
    drop = 0.42 * (1 - np.cos(np.deg2rad(hip))) + 0.40 * (1 - np.cos(np.deg2rad(knee - hip)))
    return {
        "root": (0.0, 0.945 - drop, 0.0),
        "pelvis": (25.0 * depth, 0.0, 0.0),
        "spine": (10.0 * depth, 0.0, 0.0),
        "chest": (5.0 * depth, 0.0, 0.0),
        "neck": (-15.0 * depth, 0.0, 0.0),
        "head": (-10.0 * depth, 0.0, 0.0),
        "left_thigh": (-hip - 25.0 * depth, -3.0, 3.0),
        "right_thigh": (-hip - 25.0 * depth, 3.0, -3.0),
        "left_shin": knee,
        "right_shin": knee,
        "left_foot": (ankle - 0.0, 0.0, -3.0),
        "right_foot": (ankle - 0.0, 0.0, 3.0),
        "left_upper_arm": (40.0 * depth, 0.0, -80.0),
        "right_upper_arm": (40.0 * depth, 0.0, 80.0),
        "left_forearm": 20.0,
        "right_forearm": 20.0,
    }


def _jump(skeleton: Skeleton) -> KeyframeMotion:
    stand = _crouch(0.0)
    low = _crouch(0.55)
    takeoff = _crouch(0.0)
    takeoff.update(
        {
            "left_foot": (40.0, 0.0, -3.0),
            "right_foot": (40.0, 0.0, 3.0),
            "left_toes": -30.0,
            "right_toes": -30.0,
            "left_upper_arm": (-150.0, 0.0, -80.0),
            "right_upper_arm": (-150.0, 0.0, 80.0),
        }
    )
    takeoff["root"] = (0.0, 1.0, 0.05)
    air = dict(takeoff)
    air.update(
        {
            "left_foot": (20.0, 0.0, -3.0),
            "right_foot": (20.0, 0.0, 3.0),
            "left_toes": 0.0,
            "right_toes": 0.0,
            "left_shin": 35.0,
            "right_shin": 35.0,
            "left_thigh": (-30.0, -3.0, 3.0),
            "right_thigh": (-30.0, 3.0, -3.0),
        }
    )
    air["root"] = (0.0, 1.28, 0.15)
    landing = _crouch(0.1)
    landing["root"] = (0.0, landing["root"][1], 0.30)
    absorb = _crouch(0.5)
    absorb["root"] = (0.0, absorb["root"][1], 0.30)
    end = _crouch(0.0)
    end["root"] = (0.0, end["root"][1], 0.30)
    times = [0.0, 0.5, 0.75, 0.95, 1.2, 1.45, 1.65, 2.3]
    poses = [stand, low, takeoff, air, landing, absorb, absorb, end]
    poses[-2] = dict(absorb)
    poses[-2]["root"] = (0.0, _crouch(0.3)["root"][1], 0.30)
    return _keys(skeleton, times, poses, "jump")


# ------------------------------------------------------------------------------ punch


def _guard(twist: float = 0.0, lean: float = 0.0) -> dict:
    """Boxing guard, left foot forward; ``twist`` (degrees) turns the trunk to the left (the
    right shoulder forward), ``lean`` bends it forward."""
    return {
        "root": (0.0, 0.91, 0.0),
        "pelvis": (2.0, 0.3 * twist, 0.0),
        "spine": (3.0 + 0.4 * lean, 0.3 * twist, 0.0),
        "chest": (2.0 + 0.6 * lean, 0.4 * twist, 0.0),
        "neck": (-3.0 - 0.5 * lean, -0.5 * twist, 0.0),
        "head": (-2.0 - 0.5 * lean, -0.5 * twist, 0.0),
        "left_clavicle": (0.0, 0.0, 0.0),
        "left_upper_arm": (-42.0, -16.0, -79.0),
        "left_forearm": 110.0,
        "left_hand": (0.0, 0.0, -10.0),
        "right_clavicle": (0.0, 0.0, 0.0),
        "right_upper_arm": (-35.0, 14.0, 78.0),
        "right_forearm": 120.0,
        "right_hand": (0.0, 0.0, 10.0),
        # the thighs turn back against the pelvis so the feet stay where they are
        "left_thigh": ("YXZ", -0.3 * twist, -18.0, 3.0),
        "left_shin": 12.0,
        "left_foot": (6.0, 0.0, -3.0),
        "right_thigh": ("YXZ", -0.3 * twist, 8.0, -4.0),
        "right_shin": 10.0,
        "right_foot": (-18.0, 0.0, 4.0),
    }


def _punch(skeleton: Skeleton) -> KeyframeMotion:
    """A right cross: guard, wind-up, strike (fist furthest forward at 0.80 s), recoil, guard."""

    def arm(pose: dict, upper: tuple, elbow: float) -> dict:
        pose["right_upper_arm"] = upper
        pose["right_forearm"] = elbow
        return pose

    guard = _guard()
    windup = arm(_guard(twist=-12.0), (-17.0, 16.0, 73.0), 129.0)
    drive = arm(_guard(twist=18.0, lean=6.0), (-54.0, 13.0, 62.0), 64.0)
    strike = arm(_guard(twist=30.0, lean=10.0), (-10.0, 69.0, -7.0), 2.0)
    strike["right_clavicle"] = (0.0, 8.0, 0.0)
    strike["right_hand"] = (0.0, 0.0, 0.0)
    strike["left_upper_arm"] = (-48.0, -18.0, -78.0)
    hold = arm(dict(strike), (-12.0, 66.0, -3.0), 12.0)
    recoil = arm(_guard(twist=12.0, lean=4.0), (-39.0, 2.0, 68.0), 114.0)
    times = [0.0, 0.3, 0.55, 0.7, 0.8, 0.92, 1.15, 1.5]
    poses = [guard, guard, windup, drive, strike, hold, recoil, guard]
    return _keys(skeleton, times, poses, "punch")


_BUILDERS: dict[str, Callable[[Skeleton], KeyframeMotion]] = {
    "walk": _walk,
    "run": _run,
    "idle": _idle,
    "wave": _wave,
    "jump": _jump,
    "punch": _punch,
}

MOTION_NAMES: tuple[str, ...] = tuple(_BUILDERS)


def keyframe_motion(name: str, skeleton: Skeleton) -> KeyframeMotion:
    """The built-in keyframe motion ``name`` on ``skeleton`` (the built-in humanoid)."""
    try:
        return _BUILDERS[name](skeleton)
    except KeyError:
        raise KeyError(f"no built-in motion {name!r}; choose from {MOTION_NAMES}") from None
