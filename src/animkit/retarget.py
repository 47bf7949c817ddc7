"""Retargeting: play a motion on another skeleton (other proportions, names and rest pose).

* :func:`guess_mapping`: source joint name -> target joint name for the common naming
  conventions (CMU BVH and ASF, Mixamo, Bandai Namco, MakeHuman, the built-in humanoid,
  cgspeed/delfem2, ...). Names are normalised (namespace prefixes such as ``mixamorig:``,
  case, separators, side markers ``Left``/``Right``/``L``/``R``/``_l``/``_r``), the limbs and
  the spine are found from the hierarchy (hips = the common ancestor of the thighs and the
  spine, chest = the common ancestor of the arms and the head) and each limb joint gets a
  canonical role (clavicle, upper arm, forearm, hand, thigh, shin, foot, toe per side) by name,
  else by its place in the chain. Spine and neck chains of different lengths are matched end
  to end. Joints left over with the same normalised name are paired too.
* :func:`retarget`: world-space rotation transfer relative to each rest pose. For each mapped
  pair the target's world orientation is the source's world change since its rest pose
  applied to the target's rest orientation, after a per-bone *rest correction*: the rotation
  that turns the target's rest bone directions onto the source's (so an A-pose target follows
  a T-pose source). Unmapped target joints keep their rest rotation. The body's path is scaled
  by the ratio of leg lengths (which also converts units), the facing comes with the hips'
  rotation, and the source's foot contacts are kept: the target's feet are pinned over each
  contact with analytic two-bone leg IK (:func:`animkit.ik.solve_motion`), the correction
  blended in and out over :data:`BLEND_SECONDS`.
* :func:`retarget_report`: the self-check: bone-direction error (degrees) of the mapped bones
  and the foot sliding of source and result.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .body import body_root
from .contacts import body_height, find_feet, foot_contacts, foot_sliding
from .errors import MotionError
from .kinematics import forward_kinematics_arrays, local_rotations, world_rotations
from .motion import Motion, Posture
from .rotations import matrix_to_quat, quat_apply, quat_between, quat_conjugate, quat_mul
from .skeleton import Skeleton

__all__ = [
    "BLEND_SECONDS",
    "RetargetReport",
    "guess_mapping",
    "retarget",
    "retarget_report",
]

BLEND_SECONDS = 0.15  #: foot-pin corrections fade in and out over this time around a contact
_COINCIDENT = 1e-6  # fraction of the body height under which two joints coincide

# ---------------------------------------------------------------------------- names and roles

_ROLE_NAMES: dict[str, frozenset[str]] = {
    "clavicle": frozenset({"clavicle", "collar", "collarbone", "shoulder"}),
    "upper_arm": frozenset({"arm", "upperarm", "uparm", "humerus", "shoulder"}),
    "forearm": frozenset({"forearm", "lowerarm", "loarm", "elbow", "radius", "ulna"}),
    "hand": frozenset({"hand", "wrist"}),
    "thigh": frozenset({"upleg", "upperleg", "thigh", "femur", "hip"}),
    "shin": frozenset({"leg", "lowerleg", "loleg", "lowleg", "shin", "calf", "knee", "tibia"}),
    "foot": frozenset({"foot", "ankle"}),
    "toe": frozenset({"toebase", "toe", "toes", "ball", "toe0"}),
}
_HEAD_NAMES = frozenset({"head"})
_SIDE_WORD = re.compile(r"(left|right)", re.IGNORECASE)


def _strip_namespace(name: str) -> str:
    return re.split(r"[:|]", name)[-1]


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def _split_side(name: str, names: frozenset[str]) -> tuple[str, str | None]:
    """``(normalised base name, side)`` with side ``"l"``, ``"r"`` or ``None``."""
    n = _strip_namespace(name)
    m = _SIDE_WORD.search(n)
    if m:
        side = m.group(1)[0].lower()
        return _norm(n[: m.start()] + n[m.end() :]), side
    m = re.match(r"^(.*[._\-\s])([LlRr])$", n)  # suffix: Foot_L, foot.l, UpArm_R
    if m:
        return _norm(m.group(1)), m.group(2).lower()
    m = re.match(r"^([LlRr])[._\-\s](.*)$", n)  # prefix with separator: L_Foot, r-hand
    if m:
        return _norm(m.group(2)), m.group(1).lower()
    m = re.match(r"^([LR])([A-Z].*)$", n)  # LHipJoint, RThumb
    if m:
        return _norm(m.group(2)), m.group(1).lower()
    m = re.match(r"^(.*[._\-\s])([LlRr])([._\-\s].*)$", n)  # infix: Hand.L.001
    if m:
        return _norm(m.group(1) + m.group(3)), m.group(2).lower()
    m = re.match(r"^([lr])([a-z].*)$", n)  # ASF: lfemur / rfemur (only with its partner)
    if m:
        other = {"l": "r", "r": "l"}[m.group(1)] + m.group(2)
        if other in names:
            return _norm(m.group(2)), m.group(1)
    return _norm(n), None


def _skeleton_of(obj: Any, arg: str) -> Skeleton:
    if isinstance(obj, Skeleton):
        return obj
    sk = getattr(obj, "skeleton", None)
    if isinstance(sk, Skeleton):
        return sk
    raise MotionError(
        f"{arg}: expected a Skeleton, Motion, Posture or Character, got {type(obj).__name__}"
    )


class _Body:
    """Roles of one skeleton's joints, found from names and the hierarchy."""

    def __init__(self, sk: Skeleton) -> None:
        self.sk = sk
        n = len(sk)
        names = frozenset(_strip_namespace(x) for x in sk.names)
        self.base: list[str] = []
        self.side: list[str | None] = []
        for nm in sk.names:
            b, s = _split_side(nm, names)
            self.base.append(b)
            self.side.append(s)
        par = sk.parents
        self.children: list[list[int]] = [[] for _ in range(n)]
        self.depth = np.zeros(n, dtype=int)
        for j in range(n):
            if par[j] >= 0:
                self.children[par[j]].append(j)
                self.depth[j] = self.depth[par[j]] + 1
        self.roles: dict[str, int] = {}
        self._find()

    # -- hierarchy helpers
    def ancestors(self, j: int) -> list[int]:
        """``j`` and its ancestors, ``j`` first."""
        out = []
        while j >= 0:
            out.append(j)
            j = int(self.sk.parents[j])
        return out

    def lca(self, js: list[int]) -> int:
        common = set(self.ancestors(js[0]))
        for j in js[1:]:
            common &= set(self.ancestors(j))
        return max(common, key=lambda k: self.depth[k])

    def path(self, top: int, bottom: int) -> list[int]:
        """Joints strictly below ``top`` down to ``bottom`` (inclusive), top first."""
        up = self.ancestors(bottom)
        if top not in up:
            return []
        return up[: up.index(top)][::-1]

    def _named(self, side: str | None, words: frozenset[str], among=None) -> list[int]:
        idx = range(len(self.sk)) if among is None else among
        return [j for j in idx if self.side[j] == side and self.base[j] in words]

    # -- role finding
    def _find(self) -> None:
        r = self.roles
        for s in ("l", "r"):
            feet = self._named(s, _ROLE_NAMES["foot"])
            if feet:
                r[f"foot_{s}"] = min(feet, key=lambda j: (self.depth[j], j))
            hands = self._named(s, frozenset({"wrist"})) or self._named(s, frozenset({"hand"}))
            if hands:
                r[f"hand_{s}"] = min(hands, key=lambda j: (self.depth[j], j))
        if "foot_l" not in r or "foot_r" not in r:
            self._topology_limbs()
        heads = [j for j in range(len(self.sk)) if self.side[j] is None and self.base[j] == "head"]
        if heads:
            r["head"] = min(heads, key=lambda j: (self.depth[j], j))
        # spine: the hips are the common ancestor of the thighs' feet and the head (or arms)
        upper = [r[k] for k in ("head", "hand_l", "hand_r") if k in r]
        if "foot_l" in r and "foot_r" in r and upper:
            r["hips"] = self.lca([r["foot_l"], r["foot_r"], *upper])
        elif upper or "foot_l" in r:
            r["hips"] = body_root(self.sk)
        if "hand_l" in r and "hand_r" in r:
            top = [r["hand_l"], r["hand_r"]] + ([r["head"]] if "head" in r else [])
            chest = self.lca(top)
            if "hips" in r and chest != r["hips"] and r["hips"] in self.ancestors(chest):
                r["chest"] = chest
        for s in ("l", "r"):
            if f"foot_{s}" in r and "hips" in r:
                self._leg(s)
            if f"hand_{s}" in r and "chest" in r:
                self._arm(s)

    def _leg(self, s: str) -> None:
        r = self.roles
        foot = r[f"foot_{s}"]
        chain = self.path(r["hips"], foot)[:-1]  # hips (excl.) .. above the foot
        self._assign(s, chain, ["thigh", "shin"])
        toes = self._named(s, _ROLE_NAMES["toe"], self.sk.descendants(foot))
        if toes:
            r[f"toe_{s}"] = min(toes, key=lambda j: (self.depth[j], j))
        elif self.children[foot]:
            r[f"toe_{s}"] = self.children[foot][0]

    def _arm(self, s: str) -> None:
        chain = self.path(self.roles["chest"], self.roles[f"hand_{s}"])[:-1]
        self._assign(s, chain, ["clavicle", "upper_arm", "forearm"])

    def _assign(self, s: str, chain: list[int], roles: list[str]) -> None:
        """Give the chain's joints (top first) the limb roles (top first): by name, where
        names are ambiguous (``shoulder``) or missing by place from the bottom."""
        r = self.roles
        free = list(chain)
        named: dict[str, int] = {}
        for role in roles[::-1]:  # bottom first: forearm before upper arm before clavicle
            words = _ROLE_NAMES[role]
            if role == "upper_arm" and any(
                self.base[j] in {"clavicle", "collar", "collarbone"} for j in free
            ):
                words = words  # "shoulder" is the upper arm when a collar exists
            elif role == "upper_arm":
                words = words - {"shoulder"} if any(self.base[j] == "arm" for j in free) else words
            hits = [j for j in free if self.base[j] in words]
            if role == "clavicle" and not hits:
                continue
            if hits:
                j = hits[-1]
                named[role] = j
                free = [k for k in free if k != j and self.depth[k] < self.depth[j]]
        # place: the bottom roles fill the deepest remaining joints
        last = None
        for role in roles[::-1]:
            if role in named:
                last = named[role]
                continue
            above = [k for k in chain if last is None or self.depth[k] < self.depth[last]]
            above = [k for k in above if k not in named.values()]
            if role == "clavicle" or not above:
                continue
            named[role] = above[-1]
            last = above[-1]
        for role, j in named.items():
            r[f"{role}_{s}"] = j

    def _topology_limbs(self) -> None:
        """Feet and hands of a skeleton without side names: the two lowest leaves are the
        feet's toe ends, the two leaves farthest out sideways the hands; +X is the left."""
        sk = self.sk
        pos = sk.rest_positions()
        leaves = [j for j in range(len(sk)) if not self.children[j]]
        if len(leaves) < 4:
            return
        low = sorted(leaves, key=lambda j: pos[j, 1])[:2]
        rest = [j for j in leaves if j not in low]
        wide = sorted(rest, key=lambda j: -abs(pos[j, 0]))[:2]
        for tip in low:
            s = "l" if pos[tip, 0] > 0 else "r"
            anc = self.ancestors(tip)
            if len(anc) >= 4:
                self.roles.setdefault(f"foot_{s}", anc[1])
        for tip in wide:
            s = "l" if pos[tip, 0] > 0 else "r"
            self.roles.setdefault(f"hand_{s}", tip)

    def spine(self) -> list[int]:
        r = self.roles
        if "hips" in r and "chest" in r:
            return self.path(r["hips"], r["chest"])
        return []

    def neck(self) -> list[int]:
        r = self.roles
        if "chest" in r and "head" in r:
            return self.path(r["chest"], r["head"])[:-1]
        return []


def _match_chains(a: list[int], b: list[int]) -> list[tuple[int, int]]:
    """Pairs matching two chains end to end: last to last, first to first, the interior
    joints of the longer chain spread over the shorter one's."""
    if not a or not b:
        return []
    if len(a) == 1 or len(b) == 1:
        return [(a[-1], b[-1])]
    pairs = {(a[0], b[0]), (a[-1], b[-1])}
    short, long_, flip = (a, b, False) if len(a) <= len(b) else (b, a, True)
    for k in range(1, len(short) - 1):
        i = round(k * (len(long_) - 1) / (len(short) - 1))
        pairs.add((short[k], long_[i]) if not flip else (long_[i], short[k]))
    return sorted(pairs)


def guess_mapping(src: Any, dst: Any) -> dict[str, str]:
    """Source joint name -> target joint name for two humanoid skeletons.

    Args:
        src, dst: each a :class:`Skeleton`, :class:`Motion`, :class:`Posture` or
            :class:`~animkit.Character` (its skeleton is used).

    Returns:
        The mapping, in source joint order. Joints without a counterpart are left out.
    """
    ska, skb = _skeleton_of(src, "src"), _skeleton_of(dst, "dst")
    a, b = _Body(ska), _Body(skb)
    pairs: dict[int, int] = {}
    used: set[int] = set()

    def add(i: int, j: int) -> None:
        if i not in pairs and j not in used:
            pairs[i] = j
            used.add(j)

    for role, i in a.roles.items():
        if role != "chest" and role in b.roles:
            add(i, b.roles[role])
    if "chest" in a.roles and "chest" in b.roles:
        add(a.roles["chest"], b.roles["chest"])
    for i, j in _match_chains(a.spine(), b.spine()):
        add(i, j)
    for i, j in _match_chains(a.neck(), b.neck()):
        add(i, j)
    # the rest: same normalised name and side, and the parent's image is an ancestor
    key_b: dict[tuple[str, str | None], int] = {}
    for j in range(len(skb)):
        key_b.setdefault((b.base[j], b.side[j]), j)
    for i in range(len(ska)):
        j = key_b.get((a.base[i], a.side[i]))
        if i in pairs or j is None or j in used:
            continue
        pi = next((p for p in a.ancestors(i)[1:] if p in pairs), None)
        if pi is None or pairs[pi] in b.ancestors(j)[1:]:
            add(i, j)
    return {ska.names[i]: skb.names[j] for i, j in sorted(pairs.items())}


# ---------------------------------------------------------------------------- retargeting


def _rest_posture(target: Any) -> Posture:
    if isinstance(target, Posture):
        return target
    if isinstance(target, Skeleton):
        return Posture.rest(target)
    rest = getattr(target, "rest_posture", None)  # a Character
    if isinstance(rest, Posture):
        return rest
    if isinstance(target, Motion):
        return Posture.rest(target.skeleton)
    raise MotionError(
        f"target: expected a Skeleton, a Character or a Posture, got {type(target).__name__}"
    )


def _check_mapping(mapping: Any, ska: Skeleton, skb: Skeleton) -> dict[int, int]:
    if not isinstance(mapping, Mapping):
        raise MotionError(
            f"mapping: expected a dict source joint -> target joint, got {type(mapping).__name__}"
        )
    out: dict[int, int] = {}
    seen: dict[int, str] = {}
    for s, t in mapping.items():
        if s not in ska:
            raise MotionError(f"mapping: source joint {s!r} is not in the source skeleton")
        if t not in skb:
            raise MotionError(f"mapping: target joint {t!r} (for {s!r}) is not in the target")
        j = skb.index(t)
        if j in seen:
            raise MotionError(f"mapping: target joint {t!r} is mapped twice ({seen[j]!r}, {s!r})")
        seen[j] = s
        out[ska.index(s)] = j
    if not out:
        raise MotionError("mapping: no joints are mapped between the two skeletons")
    return out


def _world_rest(p: Posture) -> tuple[NDArray, NDArray]:
    """World orientations ``(J, 4)`` and positions ``(J, 3)`` of a posture."""
    fr = forward_kinematics_arrays(p.skeleton, p.rotations, p.root_position, p.translations, None)
    return matrix_to_quat(fr.rotations), fr.positions


def _bone_pairs(
    pairs: dict[int, int], ska: Skeleton, skb: Skeleton, pa: NDArray, pb: NDArray
) -> list[tuple[int, int, int, int]]:
    """``(s, s2, t, t2)``: for each mapped pair ``(s, t)`` the next mapped descendants
    ``(s2, t2)`` with ``t2`` below ``t``, skipping joints that coincide with ``s`` or ``t``
    (zero-length links such as CMU's LHipJoint) in favour of deeper ones."""
    eps_a = _COINCIDENT * max(ska.height(), 1e-12)
    eps_b = _COINCIDENT * max(skb.height(), 1e-12)
    ch_a: list[list[int]] = [[] for _ in range(len(ska))]
    for j, p in enumerate(ska.parents):
        if p >= 0:
            ch_a[p].append(j)
    out = []
    for s, t in pairs.items():
        below_t = set(skb.descendants(t))
        stack = list(ch_a[s])
        while stack:
            c = stack.pop(0)
            t2 = pairs.get(c)
            if t2 is not None and t2 in below_t:
                if np.linalg.norm(pa[c] - pa[s]) > eps_a and np.linalg.norm(pb[t2] - pb[t]) > eps_b:
                    out.append((s, c, t, t2))
                    continue
            stack.extend(ch_a[c])
    return out


def _leaf_points(sk: Skeleton, j: int, pos: NDArray, es: NDArray) -> NDArray | None:
    """A point beyond joint ``j`` in the rest pose (first child or end site away from it)."""
    eps = _COINCIDENT * max(sk.height(), 1e-12)
    todo = [j]
    while todo:
        k = todo.pop(0)
        for e in np.nonzero(sk.end_site_parents == k)[0]:
            if np.linalg.norm(es[e] - pos[j]) > eps:
                return es[e]
        for c in sk.children(k):
            if np.linalg.norm(pos[c] - pos[j]) > eps:
                return pos[c]
            todo.append(c)
    return None


def _fit_rotation(u: NDArray, v: NDArray) -> NDArray:
    """The rotation (w, x, y, z) taking unit directions ``u (n, 3)`` onto ``v (n, 3)`` best
    (Kabsch); the shortest arc for one direction or parallel ones."""
    if len(u) == 1 or np.linalg.matrix_rank(u, tol=0.05) < 2:
        return quat_between(u[0], v[0])
    h = u.T @ v
    uu, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ uu.T))
    m = vt.T @ np.diag([1.0, 1.0, d]) @ uu.T
    return matrix_to_quat(m)


@dataclass(frozen=True)
class _Plan:
    pairs: dict[int, int]
    corrections: NDArray  # (n, 4) per mapped target joint: world rest correction
    scale: float


def _leg_length(body: _Body, pos: NDArray) -> float | None:
    out = []
    for s in ("l", "r"):
        keys = [f"thigh_{s}", f"shin_{s}", f"foot_{s}"]
        if all(k in body.roles for k in keys):
            j = [body.roles[k] for k in keys]
            out.append(
                np.linalg.norm(pos[j[1]] - pos[j[0]]) + np.linalg.norm(pos[j[2]] - pos[j[1]])
            )
    return float(np.mean(out)) if out else None


def retarget(
    motion: Motion,
    target: Any,
    *,
    mapping: Mapping[str, str] | None = None,
    pin_feet: bool = True,
) -> Motion:
    """Play ``motion`` on the ``target`` skeleton.

    Args:
        motion: the source motion.
        target: a :class:`Skeleton` (rest pose: identity rotations), a
            :class:`~animkit.Character` (its rest posture) or a :class:`Posture` giving the
            target's rest pose (e.g. an A-pose).
        mapping: source joint name -> target joint name (default :func:`guess_mapping`).
        pin_feet: keep the source's foot contacts with leg IK (``False``: the plain rotation
            transfer, whose bone directions follow the source's exactly).

    Returns:
        A :class:`Motion` of the target skeleton at the source's frame time, in the target's
        units: world rotations transferred relative to the rest poses (with the per-bone rest
        correction), the body's path scaled by the leg-length ratio, feet pinned over the
        source's foot contacts.

    Raises:
        MotionError: not a motion, non-finite values, a mapping naming unknown joints, or no
            joints mapped.
    """
    if not isinstance(motion, Motion):
        raise MotionError(f"motion: expected an animkit.Motion, got {type(motion).__name__}")
    for what, arr in (("rotations", motion.rotations), ("root_positions", motion.root_positions)):
        if not np.all(np.isfinite(arr)):
            raise MotionError(f"motion.{what}: contains NaN or infinite values")
    if motion.translations is not None and not np.all(np.isfinite(motion.translations)):
        raise MotionError("motion.translations: contains NaN or infinite values")
    rest_b = _rest_posture(target)
    ska, skb = motion.skeleton, rest_b.skeleton
    if mapping is None:
        mapping = guess_mapping(ska, skb)
        if not mapping:
            raise MotionError("mapping: no joints of the two skeletons could be matched")
    pairs = _check_mapping(mapping, ska, skb)
    nf = motion.num_frames

    # rest poses (the source's: identity rotations of its skeleton)
    rest_a = Posture.rest(ska)
    qa0, pa0 = _world_rest(rest_a)
    qb0, pb0 = _world_rest(rest_b)
    esa = ska.rest_end_site_positions()
    esb = _end_sites_world(rest_b)

    # per-bone rest correction: target rest bone directions onto the source's
    bones = _bone_pairs(pairs, ska, skb, pa0, pb0)
    dirs: dict[int, tuple[list[NDArray], list[NDArray]]] = {s: ([], []) for s in pairs}
    for s, s2, t, t2 in bones:
        dirs[s][0].append(_unit(pb0[t2] - pb0[t]))
        dirs[s][1].append(_unit(pa0[s2] - pa0[s]))
    corr: dict[int, NDArray] = {}
    for s, t in pairs.items():
        u, v = dirs[s]
        if not u:
            ea, eb = _leaf_points(ska, s, pa0, esa), _leaf_points(skb, t, pb0, esb)
            if ea is not None and eb is not None:
                u, v = [_unit(eb - pb0[t])], [_unit(ea - pa0[s])]
        corr[s] = _fit_rotation(np.array(u), np.array(v)) if u else np.array([1.0, 0, 0, 0])

    # world transfer: W_b(f) = W_a(f) * W_a0^-1 * C * W_b0
    wa = world_rotations(ska, motion.rotations)  # (F, Ja, 4)
    rest_local_b = rest_b.rotations
    wb = np.empty((nf, len(skb), 4))
    inv = {t: s for s, t in pairs.items()}
    for j in range(len(skb)):
        s = inv.get(j)
        if s is not None:
            delta = quat_mul(wa[:, s], quat_conjugate(qa0[s]))
            wb[:, j] = quat_mul(delta, quat_mul(corr[s], qb0[j]))
        elif skb.parents[j] >= 0:
            wb[:, j] = quat_mul(wb[:, skb.parents[j]], rest_local_b[j])
        else:
            wb[:, j] = rest_local_b[j]
    rot_b = local_rotations(skb, wb)

    # the body's path, scaled by the leg lengths
    body_a, body_b = _Body(ska), _Body(skb)
    la, lb = _leg_length(body_a, pa0), _leg_length(body_b, pb0)
    if la and lb:
        scale = lb / la
    else:
        scale = skb.height() / max(ska.height(), 1e-12)
    hips_a = body_root(motion)
    if hips_a not in pairs:
        hips_a = min(pairs, key=lambda i: (len(_ancestors(ska, i)), i))
    hips_b = pairs[hips_a]
    fa = forward_kinematics_arrays(
        ska, motion.rotations, motion.root_positions, motion.translations, None
    )
    path = fa.positions[:, hips_a] * scale  # (F, 3) where the target's hips go
    trans_b = rest_b.local_translations()
    translations = np.broadcast_to(trans_b, (nf, len(skb), 3)).copy()
    if hips_b == 0:
        root = path
    else:  # the joints above the hips stay at rest; the hips' translation carries the body
        p = int(skb.parents[hips_b])
        local = quat_apply(quat_conjugate(qb0[p]), path - pb0[p])
        translations[:, hips_b] = local
        root = np.broadcast_to(rest_b.root_position, (nf, 3)).copy()
    keep_translations = rest_b.translations is not None or hips_b != 0
    result = Motion(
        skb,
        rot_b,
        root,
        motion.frame_time,
        translations=translations if keep_translations else None,
        name=motion.name,
    )
    return _pin_feet(motion, result, pairs, wb) if pin_feet else result


def _ancestors(sk: Skeleton, j: int) -> list[int]:
    out = []
    while j >= 0:
        out.append(j)
        j = int(sk.parents[j])
    return out


def _unit(v: NDArray) -> NDArray:
    return v / max(float(np.linalg.norm(v)), 1e-300)


def _end_sites_world(p: Posture) -> NDArray:
    sk = p.skeleton
    if not sk.num_end_sites:
        return np.zeros((0, 3))
    return p.end_site_positions()


def _smooth(x: NDArray) -> NDArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _spread(offset: NDArray, active: NDArray, blend: int) -> tuple[NDArray, NDArray]:
    """Offsets ``(F, 3)`` given on the ``active (F,)`` frames, faded out over ``blend``
    frames on either side (interpolated across gaps shorter than two blends). Returns the
    offsets and the frames where they apply."""
    nf = len(active)
    idx = np.arange(nf)
    if not active.any():
        return np.zeros((nf, 3)), np.zeros(nf, bool)
    prev = np.where(active, idx, -1)
    prev = np.maximum.accumulate(prev)
    nxt = np.where(active, idx, nf)
    nxt = np.minimum.accumulate(nxt[::-1])[::-1]
    has_p, has_n = prev >= 0, nxt < nf
    dp = np.where(has_p, idx - prev, np.inf)
    dn = np.where(has_n, nxt - idx, np.inf)
    op = offset[np.clip(prev, 0, nf - 1)]
    on = offset[np.clip(nxt, 0, nf - 1)]
    wp = np.where(has_p, _smooth(1.0 - dp / (blend + 1)), 0.0)
    wn = np.where(has_n, _smooth(1.0 - dn / (blend + 1)), 0.0)
    out = op * wp[:, None] + on * wn[:, None]
    gap = dp + dn
    short = has_p & has_n & (gap <= 2 * (blend + 1)) & ~active
    u = _smooth(np.where(short, dp / np.where(short, gap, 1.0), 0.0))
    out = np.where(short[:, None], op * (1 - u[:, None]) + on * u[:, None], out)
    out[active] = offset[active]
    used = active | (wp > 0) | (wn > 0) | short
    return out, used


def _intervals(c: NDArray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], c.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True))


def _pin_feet(source: Motion, result: Motion, pairs: dict[int, int], wb: NDArray) -> Motion:
    """Pin the target's ankles over the source's foot contacts with analytic leg IK."""
    from .ik import solve_motion

    ska, skb = source.skeleton, result.skeleton
    body_a = _Body(ska)
    feet_a = find_feet(ska, source)
    contacts = foot_contacts(source, feet_a)
    col = {j: k for k, j in enumerate(feet_a)}
    pos = result.joint_positions()
    blend = max(round(BLEND_SECONDS / result.frame_time), 1)
    targets: dict[str, NDArray] = {}
    orient: dict[str, NDArray] = {}
    for s in ("l", "r"):
        fa = body_a.roles.get(f"foot_{s}")
        ta = body_a.roles.get(f"toe_{s}")
        if fa is None or fa not in pairs or fa not in col:
            continue
        fb = pairs[fa]
        if skb.parents[fb] < 0 or skb.parents[skb.parents[fb]] < 0:
            continue
        off = np.zeros((len(result), 3))
        c_f = contacts[:, col[fa]]
        active = c_f.copy()
        for a, b in _intervals(c_f):
            off[a:b] = pos[a:b, fb].mean(axis=0) - pos[a:b, fb]
        if ta is not None and ta in pairs and ta in col:
            tb = pairs[ta]
            c_t = contacts[:, col[ta]]
            for a, b in _intervals(c_t):
                pin = pos[a:b, tb].mean(axis=0)
                only = ~c_f[a:b]
                off[a:b][only] = (pin - pos[a:b, tb])[only]
            active |= c_t
        full, used = _spread(off, active, blend)
        tg = np.where(used[:, None], pos[:, fb] + full, np.nan)
        targets[skb.names[fb]] = tg
        orient[skb.names[fb]] = np.where(used[:, None], wb[:, fb], np.nan)
    if not targets:
        return result
    return solve_motion(result, targets, method="analytic", orientations=orient)


# ---------------------------------------------------------------------------- self-check


@dataclass(frozen=True)
class RetargetReport:
    """The retargeting self-check.

    Attributes:
        mean_direction_error: mean angle (degrees) between the world directions of the
            mapped bones (joint -> next mapped joint) in source and result, over all frames.
        max_direction_error: the largest such angle (degrees).
        bones: number of mapped bones compared.
        source_sliding: foot sliding of the source (its units per second).
        result_sliding: foot sliding of the result over the source's contacts (its units/s).
        source_sliding_rel: ``source_sliding`` in body heights per second.
        result_sliding_rel: ``result_sliding`` in body heights per second.
    """

    mean_direction_error: float
    max_direction_error: float
    bones: int
    source_sliding: float
    result_sliding: float
    source_sliding_rel: float
    result_sliding_rel: float

    def __str__(self) -> str:
        return (
            f"bone directions: mean {self.mean_direction_error:.2f} deg, max "
            f"{self.max_direction_error:.2f} deg over {self.bones} bones\n"
            f"foot sliding: source {self.source_sliding:.4g}/s "
            f"({self.source_sliding_rel:.4f} heights/s), result {self.result_sliding:.4g}/s "
            f"({self.result_sliding_rel:.4f} heights/s)"
        )


def retarget_report(
    source: Motion, result: Motion, mapping: Mapping[str, str] | None = None
) -> RetargetReport:
    """Bone-direction error and foot sliding of a retargeted motion.

    Args:
        source: the source motion.
        result: the retargeted motion (same number of frames).
        mapping: the mapping used (default :func:`guess_mapping` of the two skeletons).
    """
    for arg, m in (("source", source), ("result", result)):
        if not isinstance(m, Motion):
            raise MotionError(f"{arg}: expected an animkit.Motion, got {type(m).__name__}")
    if source.num_frames != result.num_frames:
        raise MotionError(f"result: has {result.num_frames} frames, the source {source.num_frames}")
    ska, skb = source.skeleton, result.skeleton
    if mapping is None:
        mapping = guess_mapping(ska, skb)
    pairs = _check_mapping(mapping, ska, skb)
    pa, pb = source.joint_positions(), result.joint_positions()
    bones = _bone_pairs(pairs, ska, skb, ska.rest_positions(), skb.rest_positions())
    if bones:
        s, s2, t, t2 = (np.array(x) for x in zip(*bones, strict=True))
        da = pa[:, s2] - pa[:, s]
        db = pb[:, t2] - pb[:, t]
        na = np.linalg.norm(da, axis=-1)
        nb = np.linalg.norm(db, axis=-1)
        cos = np.sum(da * db, axis=-1) / np.maximum(na * nb, 1e-300)
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        mean, mx = float(ang.mean()), float(ang.max())
    else:
        mean = mx = float("nan")
    feet_a = find_feet(ska, source)
    c = foot_contacts(source, feet_a)
    sl_a = foot_sliding(source, c, feet_a)
    keep = [k for k, j in enumerate(feet_a) if j in pairs]
    if keep:
        sl_b = foot_sliding(result, c[:, keep], [pairs[feet_a[k]] for k in keep])
    else:
        sl_b = float("nan")
    return RetargetReport(
        mean_direction_error=mean,
        max_direction_error=mx,
        bones=len(bones),
        source_sliding=sl_a,
        result_sliding=sl_b,
        source_sliding_rel=sl_a / body_height(source),
        result_sliding_rel=sl_b / body_height(result),
    )
