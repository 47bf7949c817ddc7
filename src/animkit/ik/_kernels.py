"""Compiled IK loops (numba), private to :mod:`animkit.ik`.

A solve runs many small dependent steps (forward kinematics of a chain of 5-15 joints, a
3x7 Jacobian, one joint rotation at a time in CCD); in numpy each of them is a handful of tiny
array operations whose call overhead (about a microsecond each) alone exceeds the 1 ms budget
for a 7-joint chain. These loops keep everything in registers.

Every kernel works on the arrays of a :class:`animkit.ik.problem.Problem` for a batch of frames
and writes the solved rotations, Euler parameters and root translation back into them; it keeps
no state. ``warm`` starts each frame's chain joints from the previous frame's solution.

Joint kinds: 0 not solved, 1 hinge (angle about ``axes[k, 0]`` in the parent's frame), 2 Euler
joint (``ndof`` intrinsic angles about ``axes[k, :ndof]``, box limits ``lo``/``hi``), 3 free
ball (no limits, updated by world rotation vectors).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_OPT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_OPT, inline="always")
def _qmat(q, m):
    w, x, y, z = q[0], q[1], q[2], q[3]
    m[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    m[0, 1] = 2.0 * (x * y - w * z)
    m[0, 2] = 2.0 * (x * z + w * y)
    m[1, 0] = 2.0 * (x * y + w * z)
    m[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    m[1, 2] = 2.0 * (y * z - w * x)
    m[2, 0] = 2.0 * (x * z - w * y)
    m[2, 1] = 2.0 * (y * z + w * x)
    m[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(**_OPT, inline="always")
def _qmul(a, b, out):
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0] = w
    out[1] = x
    out[2] = y
    out[3] = z


@njit(**_OPT)
def _rotvec_quat(v, out):
    a = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if a < 1e-12:
        out[0] = 1.0
        out[1] = 0.5 * v[0]
        out[2] = 0.5 * v[1]
        out[3] = 0.5 * v[2]
    else:
        s = math.sin(0.5 * a) / a
        out[0] = math.cos(0.5 * a)
        out[1] = s * v[0]
        out[2] = s * v[1]
        out[3] = s * v[2]
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for i in range(4):
        out[i] /= n


@njit(**_OPT)
def _quat_rotvec(q, out):
    w = q[0]
    s = 1.0
    if w < 0.0:
        s = -1.0
    x, y, z = s * q[1], s * q[2], s * q[3]
    w = abs(w)
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        out[0], out[1], out[2] = 2.0 * x, 2.0 * y, 2.0 * z
        return
    a = 2.0 * math.atan2(n, w) / n
    out[0], out[1], out[2] = a * x, a * y, a * z


@njit(**_OPT)
def _params_quat(axes, ndof, params, out):
    """Local rotation of an Euler/hinge joint: product of rotations about ``axes[i]``."""
    w, x, y, z = 1.0, 0.0, 0.0, 0.0
    for i in range(ndof):
        h = 0.5 * params[i]
        s = math.sin(h)
        bw, bx, by, bz = math.cos(h), s * axes[i, 0], s * axes[i, 1], s * axes[i, 2]
        w, x, y, z = (
            w * bw - x * bx - y * by - z * bz,
            w * bx + x * bw + y * bz - z * by,
            w * by - x * bz + y * bw + z * bx,
            w * bz + x * by - y * bx + z * bw,
        )
    out[0] = w
    out[1] = x
    out[2] = y
    out[3] = z


@njit(**_OPT)
def apply_params(kind, axes, ndof, params, q):
    """Rebuild ``q (F, n, 4)`` of hinge and Euler joints from ``params (F, n, 3)``."""
    for f in range(q.shape[0]):
        for k in range(q.shape[1]):
            if kind[k] == 1 or kind[k] == 2:
                _params_quat(axes[k], ndof[k], params[f, k], q[f, k])


@njit(**_OPT)
def _fk(parent, t, q, R, p):
    m = np.empty((3, 3))
    for k in range(parent.shape[0]):
        _qmat(q[k], m)
        a = parent[k]
        if a < 0:
            R[k] = m
            p[k] = t[k]
        else:
            for i in range(3):
                p[k, i] = (
                    p[a, i] + R[a, i, 0] * t[k, 0] + R[a, i, 1] * t[k, 1] + R[a, i, 2] * t[k, 2]
                )
                for j in range(3):
                    R[k, i, j] = R[a, i, 0] * m[0, j] + R[a, i, 1] * m[1, j] + R[a, i, 2] * m[2, j]


@njit(**_OPT)
def _effectors(e_node, e_off, R, p, out):
    for e in range(e_node.shape[0]):
        s = e_node[e]
        for i in range(3):
            out[e, i] = (
                p[s, i]
                + R[s, i, 0] * e_off[e, 0]
                + R[s, i, 1] * e_off[e, 1]
                + R[s, i, 2] * e_off[e, 2]
            )


@njit(**_OPT)
def _ori_error(q_target, R, out):
    """World rotation vector taking segment orientation ``R`` to ``q_target``."""
    qc = np.empty(4)
    # quaternion of R (Shepperd)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 0.5 / math.sqrt(tr + 1.0)
        qc[0] = 0.25 / s
        qc[1] = (R[2, 1] - R[1, 2]) * s
        qc[2] = (R[0, 2] - R[2, 0]) * s
        qc[3] = (R[1, 0] - R[0, 1]) * s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        qc[0] = (R[2, 1] - R[1, 2]) / s
        qc[1] = 0.25 * s
        qc[2] = (R[0, 1] + R[1, 0]) / s
        qc[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        qc[0] = (R[0, 2] - R[2, 0]) / s
        qc[1] = (R[0, 1] + R[1, 0]) / s
        qc[2] = 0.25 * s
        qc[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        qc[0] = (R[1, 0] - R[0, 1]) / s
        qc[1] = (R[0, 2] + R[2, 0]) / s
        qc[2] = (R[1, 2] + R[2, 1]) / s
        qc[3] = 0.25 * s
    qc[1] = -qc[1]
    qc[2] = -qc[2]
    qc[3] = -qc[3]
    d = np.empty(4)
    _qmul(q_target, qc, d)
    _quat_rotvec(d, out)


@njit(**_OPT)
def _errors(e_pos, target, active, o_node, o_target, o_active, R, out_pos, out_ori):
    """Per-effector position error and orientation error (radians); -1 where inactive."""
    v = np.empty(3)
    for e in range(e_pos.shape[0]):
        if active[e]:
            d = 0.0
            for i in range(3):
                d += (target[e, i] - e_pos[e, i]) ** 2
            out_pos[e] = math.sqrt(d)
        else:
            out_pos[e] = -1.0
        if o_active[e]:
            _ori_error(o_target[e], R[o_node[e]], v)
            out_ori[e] = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        else:
            out_ori[e] = -1.0


@njit(**_OPT)
def _axis(k, i, kind, parent, axes, params, R, q, u):
    """World axis ``u`` of rotational DOF ``i`` of joint ``k``."""
    a = parent[k]
    if kind[k] == 3:
        u[0] = 0.0
        u[1] = 0.0
        u[2] = 0.0
        u[i] = 1.0
        return
    m = np.eye(3) if a < 0 else R[a].copy()
    if i > 0:
        qq = np.empty(4)
        _params_quat(axes[k], i, params[k], qq)
        mm = np.empty((3, 3))
        _qmat(qq, mm)
        m = m @ mm
    for r in range(3):
        u[r] = m[r, 0] * axes[k, i, 0] + m[r, 1] * axes[k, i, 1] + m[r, 2] * axes[k, i, 2]


@njit(**_OPT)
def _rotate_ball(k, parent, R, w, q):
    """Apply the world rotation vector ``w`` to free ball joint ``k``."""
    a = parent[k]
    loc = np.empty(3)
    if a < 0:
        loc[:] = w
    else:
        for i in range(3):
            loc[i] = R[a, 0, i] * w[0] + R[a, 1, i] * w[1] + R[a, 2, i] * w[2]
    d = np.empty(4)
    _rotvec_quat(loc, d)
    t = np.empty(4)
    _qmul(d, q[k], t)
    n = math.sqrt(t[0] ** 2 + t[1] ** 2 + t[2] ** 2 + t[3] ** 2)
    for i in range(4):
        q[k, i] = t[i] / n


@njit(**_OPT)
def _best_angle(u, a, b):
    """Angle about unit ``u`` that best turns vector ``a`` towards ``b``."""
    da = a[0] * u[0] + a[1] * u[1] + a[2] * u[2]
    db = b[0] * u[0] + b[1] * u[1] + b[2] * u[2]
    ax, ay, az = a[0] - da * u[0], a[1] - da * u[1], a[2] - da * u[2]
    bx, by, bz = b[0] - db * u[0], b[1] - db * u[1], b[2] - db * u[2]
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    s = cx * u[0] + cy * u[1] + cz * u[2]
    c = ax * bx + ay * by + az * bz
    if abs(s) < 1e-300 and abs(c) < 1e-300:
        return 0.0
    return math.atan2(s, c)


@njit(**_OPT)
def _turn_joint(k, kind, parent, axes, ndof, lo, hi, params, R, p, q, a_vecs, b_vecs, nv):
    """Turn joint ``k`` so that the vectors ``a_vecs[:nv]`` (from the joint, world) point along
    ``b_vecs[:nv]`` as well as its DOF and limits allow; ``a_vecs`` are updated in place."""
    u = np.empty(3)
    if kind[k] == 3 and nv == 1:
        a = a_vecs[0]
        b = b_vecs[0]
        na = math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
        nb = math.sqrt(b[0] ** 2 + b[1] ** 2 + b[2] ** 2)
        if na < 1e-12 or nb < 1e-12:
            return
        c = np.empty(3)
        c[0] = a[1] * b[2] - a[2] * b[1]
        c[1] = a[2] * b[0] - a[0] * b[2]
        c[2] = a[0] * b[1] - a[1] * b[0]
        sn = math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2) / (na * nb)
        cs = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb)
        ang = math.atan2(sn, cs)
        nc = math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2)
        if nc < 1e-14:
            if cs > 0:
                return
            # opposite: any perpendicular axis
            c[0], c[1], c[2] = 0.0, -a[2], a[1]
            if abs(a[0]) > 0.9 * na:
                c[0], c[1], c[2] = a[1], -a[0], 0.0
            nc = math.sqrt(c[0] ** 2 + c[1] ** 2 + c[2] ** 2)
        for i in range(3):
            c[i] *= ang / nc
        _rotate_ball(k, parent, R, c, q)
        _rot_vec(c, a_vecs[0])
        return
    rounds = 1 if kind[k] == 1 else 3
    n_ax = ndof[k]
    if kind[k] == 3:
        rounds = 3
        n_ax = 3
    for _ in range(rounds):
        for i in range(n_ax):
            _axis(k, i, kind, parent, axes, params, R, q, u)
            s = 0.0
            c = 0.0
            for v in range(nv):
                ang = _best_angle(u, a_vecs[v], b_vecs[v])
                s += math.sin(ang) * _perp_norm(u, a_vecs[v]) * _perp_norm(u, b_vecs[v])
                c += math.cos(ang) * _perp_norm(u, a_vecs[v]) * _perp_norm(u, b_vecs[v])
            if s == 0.0 and c == 0.0:
                continue
            d = math.atan2(s, c)
            if kind[k] == 3:
                w = np.empty(3)
                for r in range(3):
                    w[r] = u[r] * d
                _rotate_ball(k, parent, R, w, q)
            else:
                old = params[k, i]
                new = min(max(old + d, lo[k, i]), hi[k, i])
                d = new - old
                params[k, i] = new
                _params_quat(axes[k], ndof[k], params[k], q[k])
                w = np.empty(3)
                for r in range(3):
                    w[r] = u[r] * d
            for v in range(nv):
                _rot_vec(w, a_vecs[v])


@njit(**_OPT)
def _perp_norm(u, a):
    d = a[0] * u[0] + a[1] * u[1] + a[2] * u[2]
    x, y, z = a[0] - d * u[0], a[1] - d * u[1], a[2] - d * u[2]
    return math.sqrt(x * x + y * y + z * z)


@njit(**_OPT)
def _rot_vec(w, a):
    """Rotate ``a`` in place by rotation vector ``w`` (Rodrigues)."""
    th = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    if th < 1e-300:
        return
    kx, ky, kz = w[0] / th, w[1] / th, w[2] / th
    c = math.cos(th)
    s = math.sin(th)
    d = kx * a[0] + ky * a[1] + kz * a[2]
    cx, cy, cz = ky * a[2] - kz * a[1], kz * a[0] - kx * a[2], kx * a[1] - ky * a[0]
    a0 = a[0] * c + cx * s + kx * d * (1 - c)
    a1 = a[1] * c + cy * s + ky * d * (1 - c)
    a2 = a[2] * c + cz * s + kz * d * (1 - c)
    a[0], a[1], a[2] = a0, a1, a2


@njit(**_OPT)
def _max_err(err_p, err_o, scale):
    m = 0.0
    for e in range(err_p.shape[0]):
        if err_p[e] > m:
            m = err_p[e]
        if err_o[e] * scale > m:
            m = err_o[e] * scale
    return m


@njit(**_OPT)
def _copy_warm(f, kind, parent, mask, active, params, q):
    """Start frame ``f``'s chain joints (not the root) from frame ``f - 1``'s solution where
    every effector they serve is constrained in both frames."""
    for k in range(kind.shape[0]):
        if kind[k] == 0 or parent[k] < 0:
            continue
        ok = True
        for e in range(mask.shape[0]):
            if mask[e, k] and not (active[f, e] and active[f - 1, e]):
                ok = False
        if ok:
            q[f, k] = q[f - 1, k]
            params[f, k] = params[f - 1, k]


@njit(**_OPT)
def _sum_err(err_p):
    s = 0.0
    for e in range(err_p.shape[0]):
        if err_p[e] > 0:
            s += err_p[e]
    return s


# --------------------------------------------------------------------------- Jacobian methods


@njit(**_OPT)
def jacobian_solve(
    parent, kind, axes, ndof, lo, hi, movroot, mask,
    e_node, e_off, e_w, o_node,
    t, q, params, target, active, o_target, o_active,
    method, tol, tol_ang, length, max_iter, warm,
    out_iter, out_err, out_ori,
):  # fmt: skip
    """Jacobian transpose (method 0), pseudo-inverse (1) or damped least squares (2)."""
    nf, n = q.shape[0], q.shape[1]
    m = e_node.shape[0]
    # columns: (node, dof) pairs, then the root translation
    nc = 0
    for k in range(n):
        if kind[k] != 0:
            nc += 3 if kind[k] == 3 else ndof[k]
    if movroot:
        nc += 3
    c_node = np.empty(nc, np.int64)
    c_dof = np.empty(nc, np.int64)
    c = 0
    for k in range(n):
        if kind[k] != 0:
            for i in range(3 if kind[k] == 3 else ndof[k]):
                c_node[c] = k
                c_dof[c] = i
                c += 1
    if movroot:
        for i in range(3):
            c_node[c] = -1
            c_dof[c] = i
            c += 1
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    ep = np.empty((m, 3))
    u = np.empty(3)
    ov = np.empty(3)
    max_step = 0.25 * length
    for f in range(nf):
        if warm and f > 0:
            _copy_warm(f, kind, parent, mask, active, params, q)
        rows = 0
        for e in range(m):
            if active[f, e]:
                rows += 3
            if o_active[f, e]:
                rows += 3
        J = np.zeros((rows, nc))
        r = np.zeros(rows)
        q_old = q[f].copy()
        pr_old = params[f].copy()
        t_old = t[f, 0].copy()
        R_old = R.copy()
        dx = np.zeros(nc)
        g_prev = np.zeros(nc)
        d_prev = np.zeros(nc)
        have_prev = False
        it = 0
        prev = np.inf
        step = 1.0
        stop = False
        while True:
            _fk(parent, t[f], q[f], R, p)
            _effectors(e_node, e_off[f], R, p, ep)
            _errors(ep, target[f], active[f], o_node, o_target[f], o_active[f], R,
                    out_err[f], out_ori[f])  # fmt: skip
            # residual (orientation rows in length units)
            row = 0
            cost = 0.0
            for e in range(m):
                if active[f, e]:
                    sc = 1.0
                    if out_err[f, e] > max_step:
                        sc = max_step / out_err[f, e]
                    for i in range(3):
                        r[row + i] = e_w[e] * sc * (target[f, e, i] - ep[e, i])
                        cost += (e_w[e] * (target[f, e, i] - ep[e, i])) ** 2
                    row += 3
                if o_active[f, e]:
                    _ori_error(o_target[f, e], R[o_node[e]], ov)
                    na = math.sqrt(ov[0] ** 2 + ov[1] ** 2 + ov[2] ** 2)
                    sc = 1.0
                    if na > 0.5:
                        sc = 0.5 / na
                    for i in range(3):
                        r[row + i] = e_w[e] * length * sc * ov[i]
                        cost += (e_w[e] * length * ov[i]) ** 2
                    row += 3
            worst = _max_err(out_err[f], out_ori[f], tol / tol_ang)
            if stop:
                break
            if cost > prev:
                # the last step made things worse: take a fraction of it, or stop
                q[f] = q_old
                params[f] = pr_old
                t[f, 0] = t_old
                have_prev = False  # restart the conjugate directions
                if step > 1.0 / 64.0:
                    step *= 0.5
                    _apply_step(dx, step, c_node, c_dof, kind, parent, axes, ndof, lo, hi,
                                params[f], q[f], t[f], R_old)  # fmt: skip
                else:
                    stop = True
                continue
            if worst <= tol or it >= max_iter:
                break
            if it > 0 and prev - cost <= 1e-9 * prev:
                break  # no progress: a limit, a local minimum or an unreachable target
            prev = cost
            step = 1.0
            q_old[:] = q[f]
            pr_old[:] = params[f]
            t_old[:] = t[f, 0]
            R_old[:] = R
            # Jacobian
            J[:, :] = 0.0
            for col in range(nc):
                k = c_node[col]
                if k < 0:
                    row = 0
                    for e in range(m):
                        if active[f, e]:
                            J[row + c_dof[col], col] = e_w[e]
                            row += 3
                        if o_active[f, e]:
                            row += 3
                    continue
                _axis(k, c_dof[col], kind, parent, axes, params[f], R, q[f], u)
                row = 0
                for e in range(m):
                    if active[f, e]:
                        if mask[e, k]:
                            dx0 = ep[e, 0] - p[k, 0]
                            dx1 = ep[e, 1] - p[k, 1]
                            dx2 = ep[e, 2] - p[k, 2]
                            J[row, col] = e_w[e] * (u[1] * dx2 - u[2] * dx1)
                            J[row + 1, col] = e_w[e] * (u[2] * dx0 - u[0] * dx2)
                            J[row + 2, col] = e_w[e] * (u[0] * dx1 - u[1] * dx0)
                        row += 3
                    if o_active[f, e]:
                        if mask[e, k]:
                            for i in range(3):
                                J[row + i, col] = e_w[e] * length * u[i]
                        row += 3
            # DOFs at a limit that the gradient pushes further out take no part
            g = J.T @ r
            for col in range(nc):
                k = c_node[col]
                if k >= 0 and kind[k] != 3:
                    i = c_dof[col]
                    if (params[f, k, i] >= hi[k, i] - 1e-12 and g[col] > 0) or (
                        params[f, k, i] <= lo[k, i] + 1e-12 and g[col] < 0
                    ):
                        J[:, col] = 0.0
                        g[col] = 0.0
            d = g
            for _rep in range(3):
                if method == 0:
                    # steepest descent J^T e made conjugate to the previous step (Polak-Ribiere,
                    # restarted when a limit joins in): still only products with J and J^T,
                    # but no longer stalled by the ill-conditioning of position + orientation
                    d = g.copy()
                    if have_prev and _rep == 0:
                        den0 = g_prev @ g_prev
                        beta = (g @ (g - g_prev)) / den0 if den0 > 0 else 0.0
                        if beta > 0.0:
                            d = g + beta * d_prev
                            if d @ g <= 0.0:
                                d = g.copy()
                    jg = J @ d
                    den = jg @ jg
                    dx = d * ((r @ jg) / den) if den > 0 else d * 0.0
                else:
                    U, S, Vt = np.linalg.svd(J, full_matrices=False)
                    ur = U.T @ r
                    smax = S[0] if S.shape[0] else 0.0
                    if method == 1:
                        inv = np.where(
                            S > 1e-6 * max(smax, 1e-300), 1.0 / np.where(S > 0, S, 1.0), 0.0
                        )
                    else:
                        # damping from the smallest singular value (Maciejewski & Klein)
                        eps = 0.05 * length
                        smin = S[-1] if S.shape[0] else 0.0
                        lam2 = 0.0
                        if smin < eps:
                            lam2 = (1.0 - (smin / eps) ** 2) * (0.1 * length) ** 2
                        inv = S / (S * S + lam2 + 1e-300)
                    dx = Vt.T @ (inv * ur)
                # DOFs on a limit that the step pushes further out: drop them and solve again
                again = False
                for col in range(nc):
                    k = c_node[col]
                    if k >= 0 and kind[k] != 3 and dx[col] != 0.0:
                        i = c_dof[col]
                        if (params[f, k, i] >= hi[k, i] - 1e-12 and dx[col] > 0) or (
                            params[f, k, i] <= lo[k, i] + 1e-12 and dx[col] < 0
                        ):
                            J[:, col] = 0.0
                            g[col] = 0.0
                            again = True
                if not again:
                    break
            if method == 0:
                g_prev[:] = g
                d_prev[:] = d
                have_prev = True
            # cap rotations per step
            big = 0.0
            for col in range(nc):
                if c_node[col] >= 0 and abs(dx[col]) > big:
                    big = abs(dx[col])
            if big > 0.5:
                dx = dx * (0.5 / big)
            _apply_step(dx, 1.0, c_node, c_dof, kind, parent, axes, ndof, lo, hi, params[f], q[f],
                        t[f], R)  # fmt: skip
            it += 1
        out_iter[f] = it


@njit(**_OPT)
def _apply_step(dx, scale, c_node, c_dof, kind, parent, axes, ndof, lo, hi, params, q, t, R):
    w = np.zeros(3)
    for col in range(dx.shape[0]):
        k = c_node[col]
        i = c_dof[col]
        if k < 0:
            t[0, i] += scale * dx[col]
        elif kind[k] == 3:
            w[i] = scale * dx[col]
            if i == 2:
                _rotate_ball(k, parent, R, w, q)
        else:
            params[k, i] = min(max(params[k, i] + scale * dx[col], lo[k, i]), hi[k, i])
            if i == ndof[k] - 1:
                _params_quat(axes[k], ndof[k], params[k], q[k])


# --------------------------------------------------------------------------- CCD


@njit(**_OPT)
def ccd_solve(
    parent, kind, axes, ndof, lo, hi, movroot, mask,
    e_node, e_off, e_w, o_node,
    t, q, params, target, active, o_target, o_active,
    tol, tol_ang, length, max_iter, warm,
    out_iter, out_err, out_ori,
):  # fmt: skip
    """Cyclic coordinate descent: joints from each effector towards the base, each turned to
    align the effector with its target, sweeps repeated."""
    nf, n = q.shape[0], q.shape[1]
    m = e_node.shape[0]
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    ep = np.empty((m, 3))
    av = np.empty((1, 3))
    bv = np.empty((1, 3))
    for f in range(nf):
        if warm and f > 0:
            _copy_warm(f, kind, parent, mask, active, params, q)
        it = 0
        best = np.inf
        stale = 0
        q_best = q[f].copy()
        p_best = params[f].copy()
        t_best = t[f, 0].copy()
        e_best = out_err[f].copy()
        while True:
            _fk(parent, t[f], q[f], R, p)
            _effectors(e_node, e_off[f], R, p, ep)
            _errors(ep, target[f], active[f], o_node, o_target[f], o_active[f], R,
                    out_err[f], out_ori[f])  # fmt: skip
            worst = _max_err(out_err[f], out_ori[f], 0.0)
            total = _sum_err(out_err[f])
            if total < best - 1e-6 * tol:
                best = total
                stale = 0
                q_best[:] = q[f]
                p_best[:] = params[f]
                t_best[:] = t[f, 0]
                e_best[:] = out_err[f]
            else:
                stale += 1
            if worst <= tol or it >= max_iter or stale >= 8:
                if stale > 0:  # end on the best iterate
                    q[f] = q_best
                    params[f] = p_best
                    t[f, 0] = t_best
                    out_err[f] = e_best
                break
            for e in range(m):
                if not active[f, e]:
                    continue
                for k in range(n - 1, -1, -1):
                    if kind[k] == 0 or not mask[e, k]:
                        continue
                    _fk(parent, t[f], q[f], R, p)
                    _effectors(e_node, e_off[f], R, p, ep)
                    for i in range(3):
                        av[0, i] = ep[e, i] - p[k, i]
                        bv[0, i] = target[f, e, i] - p[k, i]
                    _turn_joint(k, kind, parent, axes, ndof, lo, hi, params[f], R, p, q[f],
                                av, bv, 1)  # fmt: skip
                if movroot:
                    _fk(parent, t[f], q[f], R, p)
                    _effectors(e_node, e_off[f], R, p, ep)
                    for i in range(3):
                        t[f, 0, i] += target[f, e, i] - ep[e, i]
            it += 1
        out_iter[f] = it


# --------------------------------------------------------------------------- FABRIK


@njit(**_OPT)
def fabrik_solve(
    parent, kind, axes, ndof, lo, hi, movroot, mask,
    e_node, e_off, e_w, o_node,
    t, q, params, target, active, o_target, o_active,
    tol, tol_ang, length, max_iter, warm,
    out_iter, out_err, out_ori, out_pts,
):  # fmt: skip
    """FABRIK on the joint points of the chains (several effectors: centroids at the joints
    the chains share), joint rotations then rebuilt from the points within each joint's DOF
    and limits, and the points refreshed by forward kinematics before the next pass."""
    nf, n = q.shape[0], q.shape[1]
    m = e_node.shape[0]
    npt = n + m  # points: joints, then effector points
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    ep = np.empty((m, 3))
    P = np.empty((npt, 3))
    D = np.empty((npt, 3))
    pp = np.empty(npt, np.int64)  # parent point
    for k in range(n):
        pp[k] = parent[k]
    for e in range(m):
        pp[n + e] = e_node[e]
    L = np.empty(npt)
    acc = np.empty((npt, 3))
    cnt = np.empty(npt)
    pulled = np.zeros(npt, np.bool_)
    anch = np.zeros(npt, np.bool_)
    dv = np.empty(3)
    av = np.empty((npt, 3))
    bv = np.empty((npt, 3))
    for f in range(nf):
        if warm and f > 0:
            _copy_warm(f, kind, parent, mask, active, params, q)
        # points inside the solved tree: on the path from the base to an active effector
        pulled[:] = False
        for e in range(m):
            if active[f, e]:
                pulled[n + e] = True
                for k in range(n):
                    if mask[e, k]:
                        pulled[k] = True
        it = 0
        last = np.inf
        best = np.inf
        stale = 0
        q_best = q[f].copy()
        p_best = params[f].copy()
        t_best = t[f, 0].copy()
        e_best = out_err[f].copy()
        while True:
            _fk(parent, t[f], q[f], R, p)
            _effectors(e_node, e_off[f], R, p, ep)
            _errors(ep, target[f], active[f], o_node, o_target[f], o_active[f], R,
                    out_err[f], out_ori[f])  # fmt: skip
            worst = _max_err(out_err[f], out_ori[f], 0.0)
            total = _sum_err(out_err[f])
            if it == 0:
                out_pts[f, :n] = p
                out_pts[f, n:] = ep
            if total < best - 1e-6 * tol:
                best = total
                stale = 0
                q_best[:] = q[f]
                p_best[:] = params[f]
                t_best[:] = t[f, 0]
                e_best[:] = out_err[f]
            else:
                stale += 1
            if worst <= tol or it >= max_iter or stale >= 10:
                if stale > 0:  # end on the best iterate
                    q[f] = q_best
                    params[f] = p_best
                    t[f, 0] = t_best
                    out_err[f] = e_best
                break
            P[:n] = p
            P[n:] = ep
            for x in range(npt):
                a = pp[x]
                if a >= 0:
                    L[x] = math.sqrt((P[x, 0] - P[a, 0]) ** 2 + (P[x, 1] - P[a, 1]) ** 2
                                     + (P[x, 2] - P[a, 2]) ** 2)  # fmt: skip
            # anchored points cannot move: their parent joint is not solved (or the root)
            for x in range(npt):
                if not pulled[x]:
                    continue
                a = pp[x]
                if a < 0:
                    anch[x] = not movroot
                elif not pulled[a]:
                    anch[x] = True
                else:
                    anch[x] = anch[a] and kind[a] == 0 and not (movroot and pp[a] < 0)
            # forward: from the effectors towards the base
            acc[:] = 0.0
            cnt[:] = 0.0
            for x in range(npt - 1, -1, -1):
                if not pulled[x]:
                    continue
                if anch[x]:
                    D[x] = P[x]
                    continue
                if x >= n:
                    D[x] = target[f, x - n]
                elif cnt[x] > 0:
                    D[x] = acc[x] / cnt[x]
                else:
                    D[x] = P[x]
                a = pp[x]
                if a < 0 or not pulled[a] or anch[a]:
                    continue
                for i in range(3):
                    dv[i] = P[a, i] - D[x, i]
                nd = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
                for i in range(3):
                    acc[a, i] += D[x, i] + (L[x] * dv[i] / nd if nd > 1e-300 else 0.0)
                cnt[a] += 1.0
            # backward: from the anchored points (or the free root) to the effectors
            for x in range(npt):
                if not pulled[x] or anch[x]:
                    continue
                a = pp[x]
                if a < 0 or not pulled[a]:
                    continue
                for i in range(3):
                    dv[i] = D[x, i] - D[a, i]
                nd = math.sqrt(dv[0] ** 2 + dv[1] ** 2 + dv[2] ** 2)
                for i in range(3):
                    D[x, i] = D[a, i] + (L[x] * dv[i] / nd if nd > 1e-300 else P[x, i] - P[a, i])
            for x in range(npt):  # the points of this pass, for display
                out_pts[f, x] = D[x] if pulled[x] else P[x]
            if movroot and pulled[0]:
                t[f, 0] = D[0]
            # rotations from the points, parents first
            for k in range(n):
                if kind[k] == 0 or not pulled[k]:
                    continue
                _fk(parent, t[f], q[f], R, p)
                _effectors(e_node, e_off[f], R, p, ep)
                nv = 0
                for x in range(npt):
                    # the child points, and the grandchildren below a hinge: aligning those
                    # too sets the twist that puts the hinge's plane through its target
                    a = pp[x]
                    if not pulled[x] or a < 0:
                        continue
                    if a == k or (a < n and pp[a] == k and kind[a] == 1):
                        src = ep[x - n] if x >= n else p[x]
                        for i in range(3):
                            av[nv, i] = src[i] - p[k, i]
                            bv[nv, i] = D[x, i] - p[k, i]
                        nv += 1
                if nv:
                    _turn_joint(k, kind, parent, axes, ndof, lo, hi, params[f], R, p, q[f],
                                av, bv, nv)  # fmt: skip
            # hinges and limits: points placed off a hinge's plane or beyond a limit would
            # stall the point passes, so the constrained joints then take one CCD turn each
            # (every joint, once the passes gain less than a tenth per iteration)
            slow = total > 0.9 * last
            last = total
            for e in range(m):
                if not active[f, e]:
                    continue
                for k in range(n - 1, -1, -1):
                    if kind[k] == 0 or (kind[k] == 3 and not slow) or not mask[e, k]:
                        continue
                    _fk(parent, t[f], q[f], R, p)
                    _effectors(e_node, e_off[f], R, p, ep)
                    for i in range(3):
                        av[0, i] = ep[e, i] - p[k, i]
                        bv[0, i] = target[f, e, i] - p[k, i]
                    _turn_joint(k, kind, parent, axes, ndof, lo, hi, params[f], R, p, q[f],
                                av, bv, 1)  # fmt: skip
            it += 1
        out_iter[f] = it


# --------------------------------------------------------------------------- analytic helpers


@njit(**_OPT)
def qmul_rows(a, b, out):
    """Hamilton products of ``(N, 4)`` rows: ``out[i] = a[i] * b[i]`` (no normalisation)."""
    for r in range(out.shape[0]):
        aw, ax, ay, az = a[r, 0], a[r, 1], a[r, 2], a[r, 3]
        bw, bx, by, bz = b[r, 0], b[r, 1], b[r, 2], b[r, 3]
        out[r, 0] = aw * bw - ax * bx - ay * by - az * bz
        out[r, 1] = aw * bx + ax * bw + ay * bz - az * by
        out[r, 2] = aw * by - ax * bz + ay * bw + az * bx
        out[r, 3] = aw * bz + ax * by - ay * bx + az * bw


@njit(**_OPT)
def qrot_rows(q, v, out):
    """``(N, 3)`` vectors ``v`` rotated by unit quaternions ``q (N, 4)``."""
    for r in range(out.shape[0]):
        w, x, y, z = q[r, 0], q[r, 1], q[r, 2], q[r, 3]
        v0, v1, v2 = v[r, 0], v[r, 1], v[r, 2]
        t0 = 2.0 * (y * v2 - z * v1)
        t1 = 2.0 * (z * v0 - x * v2)
        t2 = 2.0 * (x * v1 - y * v0)
        out[r, 0] = v0 + w * t0 + (y * t2 - z * t1)
        out[r, 1] = v1 + w * t1 + (z * t0 - x * t2)
        out[r, 2] = v2 + w * t2 + (x * t1 - y * t0)


@njit(**_OPT)
def node_frames(parent, q, t, wq, wp):
    """World orientations ``wq (F, n, 4)`` and positions ``wp (F, n, 3)`` from local rotations
    ``q (F, n, 4)`` and translations ``t (F, n, 3)``, parents before children."""
    one_q = np.empty((1, 4))
    one_v = np.empty((1, 3))
    for f in range(q.shape[0]):
        for k in range(parent.shape[0]):
            a = parent[k]
            if a < 0:
                wq[f, k] = q[f, k]
                wp[f, k] = t[f, k]
            else:
                qmul_rows(wq[f, a : a + 1], q[f, k : k + 1], one_q)
                wq[f, k] = one_q[0]
                qrot_rows(wq[f, a : a + 1], t[f, k : k + 1], one_v)
                for i in range(3):
                    wp[f, k, i] = wp[f, a, i] + one_v[0, i]


@njit(**_OPT)
def _wrap_pi(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(**_OPT)
def clamp_euler_rows(q, order, ndof, axes, lo, hi, out_par, out_q):
    """Project local rotations ``q (N, 4)`` onto an Euler joint (kind 2): the intrinsic
    angles of ``order`` (3 axis indices; Bernardes & Viollet's direct method, as
    :func:`animkit.rotations.quat_to_euler`), of the two equivalent triples the one nearest
    the box ``lo``/``hi``, clamped; ``out_par (N, 3)`` the angles, ``out_q (N, 4)`` the
    rotation they give (:func:`animkit.ik.problem.params_from_quats` in one loop)."""
    i, j, k = order[2], order[1], order[0]  # extrinsic working sequence (reversed)
    proper = i == k
    if proper:
        k = 3 - i - j
    sign = float((i - j) * (j - k) * (k - i) // 2)
    mid = np.zeros(3)
    for d in range(3):
        if np.isfinite(lo[d]) and np.isfinite(hi[d]):
            mid[d] = 0.5 * (lo[d] + hi[d])
    raw = np.empty((2, 3))
    for r in range(q.shape[0]):
        n = math.sqrt(q[r, 0] ** 2 + q[r, 1] ** 2 + q[r, 2] ** 2 + q[r, 3] ** 2)
        w = q[r, 0] / n
        qi, qj, qk = q[r, 1 + i] / n, q[r, 1 + j] / n, q[r, 1 + k] / n * sign
        if proper:
            a, b, c, dd = w, qi, qj, qk
        else:
            a, b, c, dd = w - qj, qi + qk, qj + w, qk - qi
        t2 = 2.0 * math.atan2(math.hypot(c, dd), math.hypot(a, b))
        hs = math.atan2(b, a)
        hd = math.atan2(dd, c)
        lock0 = abs(t2) < 1e-7
        lockpi = abs(t2 - math.pi) < 1e-7
        first = hs - hd
        third = hs + hd
        if lock0 or lockpi:
            first = 0.0
        if lock0:
            third = 2.0 * hs
        elif lockpi:
            third = 2.0 * hd
        if not proper:
            third = third * sign
            t2 = t2 - 0.5 * math.pi
        raw[0, 0] = _wrap_pi(third)
        raw[0, 1] = t2
        raw[0, 2] = _wrap_pi(first)
        raw[1, 0] = raw[0, 0] + math.pi
        raw[1, 2] = raw[0, 2] + math.pi
        raw[1, 1] = -raw[0, 1] if proper else math.pi - raw[0, 1]
        best_v = np.inf
        for s in range(2):
            v = 0.0
            for d in range(3):
                x = mid[d] + _wrap_pi(raw[s, d] - mid[d])
                raw[s, d] = x
                v += max(lo[d] - x, 0.0) + max(x - hi[d], 0.0)
            if ndof == 2:
                v += abs(_wrap_pi(raw[s, 2]))
            if s == 0 or v < best_v - 1e-12:
                best_v = v
                for d in range(3):
                    out_par[r, d] = min(max(raw[s, d], lo[d]), hi[d])
        if ndof == 2:
            out_par[r, 2] = 0.0
        _params_quat(axes, ndof, out_par[r], out_q[r])
