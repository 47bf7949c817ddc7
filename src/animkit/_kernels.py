"""Compiled kernels (numba) behind the public array functions.

These are private: callers go through :mod:`animkit.kinematics` and :mod:`animkit.io.bvh`,
which validate shapes and dtypes first. Every kernel writes into arrays the caller allocated and
keeps no state, so it is safe in threads and worker processes. ``cache=True`` stores the
machine code next to this file (or in numba's cache directory) so later processes skip the
compile.

Why numba: forward kinematics is a dependent walk down the joint tree; in numpy it costs one
pass over all frames per joint and operation (about 10 array passes per joint), which caps a
plain implementation at a few million joint-frames per second. A fused loop does the quaternion
products and offsets in registers, frame by frame.

Euler angles from BVH files are in degrees. ``_sincos_deg`` reduces them exactly to
``[-45, 45]`` degrees (``x - 90 k`` is exact in floating point), then evaluates Taylor
polynomials of the remainder in radians: accurate to about 1e-16 (better than ``np.sin`` of
``np.deg2rad``, exact at multiples of 90 degrees), branch-light so LLVM vectorises the loop, and
about 6 times faster than libm's double-precision sin and cos here. Trigonometry is most of the
cost of turning channel values into rotations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_D2R = math.pi / 180.0


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _sincos_deg(v):
    """(sin, cos) of ``v`` degrees (finite ``v``)."""
    k = np.floor(v * (1.0 / 90.0) + 0.5)
    r = (v - k * 90.0) * _D2R
    r2 = r * r
    s = r * (
        1.0
        + r2
        * (
            -1.0 / 6.0
            + r2
            * (
                1.0 / 120.0
                + r2
                * (
                    -1.0 / 5040.0
                    + r2
                    * (
                        1.0 / 362880.0
                        + r2
                        * (
                            -1.0 / 39916800.0
                            + r2 * (1.0 / 6227020800.0 + r2 * (-1.0 / 1307674368000.0))
                        )
                    )
                )
            )
        )
    )
    c = 1.0 + r2 * (
        -0.5
        + r2
        * (
            1.0 / 24.0
            + r2
            * (
                -1.0 / 720.0
                + r2
                * (
                    1.0 / 40320.0
                    + r2
                    * (
                        -1.0 / 3628800.0
                        + r2
                        * (
                            1.0 / 479001600.0
                            + r2 * (-1.0 / 87178291200.0 + r2 * (1.0 / 20922789888000.0))
                        )
                    )
                )
            )
        )
    )
    q = np.int64(k) & 3
    swap = (q & 1) == 1
    ss = c if swap else s
    cc = s if swap else c
    if q == 1 or q == 2:
        cc = -cc
    if q >= 2:
        ss = -ss
    return ss, cc


@njit(cache=True, nogil=True, error_model="numpy")
def sincos_deg(x, s_out, c_out):
    """Elementwise sin and cos of ``x`` (degrees); 1-D arrays of equal size."""
    for i in range(x.size):
        s, c = _sincos_deg(x[i])
        s_out[i] = s
        c_out[i] = c


@njit(cache=True, nogil=True)
def gather_half_angles(values, rot_idx, out):
    """out[f, j, k] = values[f, rot_idx[j, k]] / 2, or 0 where rot_idx is -1. Angles of 1e9
    degrees and more are first reduced exactly (fmod 360) so the polynomial stays accurate."""
    nf = values.shape[0]
    nj = rot_idx.shape[0]
    for f in range(nf):
        for j in range(nj):
            for k in range(3):
                c = rot_idx[j, k]
                if c < 0:
                    out[f, j, k] = 0.0
                else:
                    a = values[f, c]
                    if abs(a) >= 1e9:
                        a = np.fmod(a, 360.0)
                    out[f, j, k] = 0.5 * a


@njit(cache=True, nogil=True)
def compose_axis_quats(s_half, c_half, rot_axis, out):
    """out[f, j] = e(0) * e(1) * e(2), e(k) = (c, s along axis rot_axis[j, k]) (Hamilton).

    s_half, c_half: (F, J, 3) sin/cos of the half angles (0 and 1 for absent channels);
    rot_axis: (J, 3) axis 0/1/2 of each elementary rotation; out: (F, J, 4). A product with an
    axis-aligned quaternion needs 8 multiplications; the branch on the axis follows the same
    pattern for every frame, so it predicts well (faster than a branch-free general product).
    """
    nf = s_half.shape[0]
    nj = s_half.shape[1]
    for f in range(nf):
        for j in range(nj):
            w = 1.0
            x = 0.0
            y = 0.0
            z = 0.0
            for k in range(3):
                sn = s_half[f, j, k]
                cs = c_half[f, j, k]
                ax = rot_axis[j, k]
                if ax == 0:
                    w, x, y, z = w * cs - x * sn, x * cs + w * sn, y * cs + z * sn, z * cs - y * sn
                elif ax == 1:
                    w, x, y, z = w * cs - y * sn, x * cs - z * sn, y * cs + w * sn, z * cs + x * sn
                else:
                    w, x, y, z = w * cs - z * sn, x * cs + y * sn, y * cs - x * sn, z * cs + w * sn
            out[f, j, 0] = w
            out[f, j, 1] = x
            out[f, j, 2] = y
            out[f, j, 3] = z


_CHUNK = 512  # frames per block: the scratch arrays stay in L2 cache and are reused


@njit(cache=True, nogil=True)
def _euler_blocks(values, rot_idx, rot_axis, out):
    nf = values.shape[0]
    nj = rot_idx.shape[0]
    half = np.empty((_CHUNK, nj, 3))
    s = np.empty((_CHUNK, nj, 3))
    c = np.empty((_CHUNK, nj, 3))
    for f0 in range(0, nf, _CHUNK):
        f1 = min(f0 + _CHUNK, nf)
        n = f1 - f0
        gather_half_angles(values[f0:f1], rot_idx, half[:n])
        sincos_deg(half[:n].reshape(-1), s[:n].reshape(-1), c[:n].reshape(-1))
        compose_axis_quats(s[:n], c[:n], rot_axis, out[f0:f1])


def euler_channels_to_quat(values, rot_idx, rot_axis):
    """Quaternions ``(F, J, 4)`` from Euler channels in degrees.

    values: (F, C) float64 channel values; rot_idx: (J, 3) int64 column of each rotation
    channel in file order (-1 where a joint has fewer than 3); rot_axis: (J, 3) int64 axis
    (0, 1, 2) of each. The rotation of joint j is the product of its elementary rotations in
    channel order (intrinsic Euler angles, the BVH rule). Works in blocks of frames so the
    intermediate sines and cosines never leave the cache.
    """
    out = np.empty((values.shape[0], rot_idx.shape[0], 4))
    _euler_blocks(values, rot_idx, rot_axis, out)
    return out


@njit(cache=True, nogil=True)
def fk_positions(rot, root_pos, trans, use_trans, offsets, parents, out):
    """World joint positions.

    (The three FK kernels repeat their translation lookup on purpose: moving it into an
    inlined helper that returns a tuple made this kernel three times slower.)

    rot: (F, J, 4) unit local rotations; root_pos: (F, 3) translation of joint 0; trans:
    (F, J, 3) local translations used for joints > 0 when ``use_trans`` (else ``offsets``
    (J, 3)); parents: (J,) parent-before-child; out: (F, J, 3).
    """
    nf = rot.shape[0]
    nj = rot.shape[1]
    wq = np.empty((nj, 4))
    for f in range(nf):
        for j in range(nj):
            qw = rot[f, j, 0]
            qx = rot[f, j, 1]
            qy = rot[f, j, 2]
            qz = rot[f, j, 3]
            if j == 0:
                tx = root_pos[f, 0]
                ty = root_pos[f, 1]
                tz = root_pos[f, 2]
            elif use_trans:
                tx = trans[f, j, 0]
                ty = trans[f, j, 1]
                tz = trans[f, j, 2]
            else:
                tx = offsets[j, 0]
                ty = offsets[j, 1]
                tz = offsets[j, 2]
            p = parents[j]
            if p < 0:
                out[f, j, 0] = tx
                out[f, j, 1] = ty
                out[f, j, 2] = tz
                wq[j, 0] = qw
                wq[j, 1] = qx
                wq[j, 2] = qy
                wq[j, 3] = qz
            else:
                pw = wq[p, 0]
                px = wq[p, 1]
                py = wq[p, 2]
                pz = wq[p, 3]
                # rotate t by the parent's world rotation: t + 2w(u x t) + 2u x (u x t)
                cx = 2.0 * (py * tz - pz * ty)
                cy = 2.0 * (pz * tx - px * tz)
                cz = 2.0 * (px * ty - py * tx)
                out[f, j, 0] = out[f, p, 0] + tx + pw * cx + (py * cz - pz * cy)
                out[f, j, 1] = out[f, p, 1] + ty + pw * cy + (pz * cx - px * cz)
                out[f, j, 2] = out[f, p, 2] + tz + pw * cz + (px * cy - py * cx)
                wq[j, 0] = pw * qw - px * qx - py * qy - pz * qz
                wq[j, 1] = pw * qx + px * qw + py * qz - pz * qy
                wq[j, 2] = pw * qy - px * qz + py * qw + pz * qx
                wq[j, 3] = pw * qz + px * qy - py * qx + pz * qw


@njit(cache=True, nogil=True)
def fk_frames(rot, root_pos, trans, use_trans, offsets, parents, joints, out_r, out_p):
    """World segment frames: out_r (F, J, 3, 3) rotation matrices, out_p (F, J, 3) origins,
    computed for the joints listed in ``joints`` (in parent-before-child order; all joints,
    or one sub-tree whose parent's frame is already in the outputs). Other arguments as for
    :func:`fk_positions`."""
    nf = rot.shape[0]
    for f in range(nf):
        for j in joints:
            w = rot[f, j, 0]
            x = rot[f, j, 1]
            y = rot[f, j, 2]
            z = rot[f, j, 3]
            l00 = 1.0 - 2.0 * (y * y + z * z)
            l01 = 2.0 * (x * y - w * z)
            l02 = 2.0 * (x * z + w * y)
            l10 = 2.0 * (x * y + w * z)
            l11 = 1.0 - 2.0 * (x * x + z * z)
            l12 = 2.0 * (y * z - w * x)
            l20 = 2.0 * (x * z - w * y)
            l21 = 2.0 * (y * z + w * x)
            l22 = 1.0 - 2.0 * (x * x + y * y)
            if j == 0:
                tx = root_pos[f, 0]
                ty = root_pos[f, 1]
                tz = root_pos[f, 2]
            elif use_trans:
                tx = trans[f, j, 0]
                ty = trans[f, j, 1]
                tz = trans[f, j, 2]
            else:
                tx = offsets[j, 0]
                ty = offsets[j, 1]
                tz = offsets[j, 2]
            p = parents[j]
            if p < 0:
                out_p[f, j, 0] = tx
                out_p[f, j, 1] = ty
                out_p[f, j, 2] = tz
                out_r[f, j, 0, 0] = l00
                out_r[f, j, 0, 1] = l01
                out_r[f, j, 0, 2] = l02
                out_r[f, j, 1, 0] = l10
                out_r[f, j, 1, 1] = l11
                out_r[f, j, 1, 2] = l12
                out_r[f, j, 2, 0] = l20
                out_r[f, j, 2, 1] = l21
                out_r[f, j, 2, 2] = l22
            else:
                for r in range(3):
                    a0 = out_r[f, p, r, 0]
                    a1 = out_r[f, p, r, 1]
                    a2 = out_r[f, p, r, 2]
                    out_p[f, j, r] = out_p[f, p, r] + a0 * tx + a1 * ty + a2 * tz
                    out_r[f, j, r, 0] = a0 * l00 + a1 * l10 + a2 * l20
                    out_r[f, j, r, 1] = a0 * l01 + a1 * l11 + a2 * l21
                    out_r[f, j, r, 2] = a0 * l02 + a1 * l12 + a2 * l22


@njit(cache=True, nogil=True)
def fk_affine(rot, root_pos, trans, use_trans, scale, offsets, parents, out_m):
    """World affine frames with per-joint scale: M_j = M_p @ T(t_j) @ R(q_j) @ S(s_j).

    rot: (F, J, 4); root_pos: (F, 3); trans: (F, J, 3) used for joints > 0 when ``use_trans``
    (else ``offsets``); scale: (F, J, 3); out_m: (F, J, 3, 4) linear part and translation.
    """
    nf = rot.shape[0]
    nj = rot.shape[1]
    for f in range(nf):
        for j in range(nj):
            w = rot[f, j, 0]
            x = rot[f, j, 1]
            y = rot[f, j, 2]
            z = rot[f, j, 3]
            sx = scale[f, j, 0]
            sy = scale[f, j, 1]
            sz = scale[f, j, 2]
            l00 = (1.0 - 2.0 * (y * y + z * z)) * sx
            l01 = 2.0 * (x * y - w * z) * sy
            l02 = 2.0 * (x * z + w * y) * sz
            l10 = 2.0 * (x * y + w * z) * sx
            l11 = (1.0 - 2.0 * (x * x + z * z)) * sy
            l12 = 2.0 * (y * z - w * x) * sz
            l20 = 2.0 * (x * z - w * y) * sx
            l21 = 2.0 * (y * z + w * x) * sy
            l22 = (1.0 - 2.0 * (x * x + y * y)) * sz
            if j == 0:
                tx = root_pos[f, 0]
                ty = root_pos[f, 1]
                tz = root_pos[f, 2]
            elif use_trans:
                tx = trans[f, j, 0]
                ty = trans[f, j, 1]
                tz = trans[f, j, 2]
            else:
                tx = offsets[j, 0]
                ty = offsets[j, 1]
                tz = offsets[j, 2]
            p = parents[j]
            if p < 0:
                out_m[f, j, 0, 0] = l00
                out_m[f, j, 0, 1] = l01
                out_m[f, j, 0, 2] = l02
                out_m[f, j, 1, 0] = l10
                out_m[f, j, 1, 1] = l11
                out_m[f, j, 1, 2] = l12
                out_m[f, j, 2, 0] = l20
                out_m[f, j, 2, 1] = l21
                out_m[f, j, 2, 2] = l22
                out_m[f, j, 0, 3] = tx
                out_m[f, j, 1, 3] = ty
                out_m[f, j, 2, 3] = tz
            else:
                for r in range(3):
                    a0 = out_m[f, p, r, 0]
                    a1 = out_m[f, p, r, 1]
                    a2 = out_m[f, p, r, 2]
                    out_m[f, j, r, 3] = out_m[f, p, r, 3] + a0 * tx + a1 * ty + a2 * tz
                    out_m[f, j, r, 0] = a0 * l00 + a1 * l10 + a2 * l20
                    out_m[f, j, r, 1] = a0 * l01 + a1 * l11 + a2 * l21
                    out_m[f, j, r, 2] = a0 * l02 + a1 * l12 + a2 * l22


# ------------------------------------------------------------------------------ skinning


@njit(cache=True, nogil=True, fastmath=True)
def lbs(bones, idx, w, verts, normals, out_v, out_n, do_normals):
    """Linear blend skinning of one or more frames.

    bones: (F, B, 3, 4) bone matrices (world @ inverse bind); idx, w: (V, K) influences;
    verts: (V, 3); normals: (V, 3) (ignored unless do_normals); out_v, out_n: (F, V, 3).
    The weighted bone matrices are summed first, then applied once (12 values per vertex).
    """
    nf = bones.shape[0]
    nv = verts.shape[0]
    nk = idx.shape[1]
    for f in range(nf):
        for v in range(nv):
            m00 = m01 = m02 = m03 = 0.0
            m10 = m11 = m12 = m13 = 0.0
            m20 = m21 = m22 = m23 = 0.0
            for k in range(nk):
                wk = w[v, k]
                if wk == 0.0:
                    continue
                b = bones[f, idx[v, k]]
                m00 += wk * b[0, 0]
                m01 += wk * b[0, 1]
                m02 += wk * b[0, 2]
                m03 += wk * b[0, 3]
                m10 += wk * b[1, 0]
                m11 += wk * b[1, 1]
                m12 += wk * b[1, 2]
                m13 += wk * b[1, 3]
                m20 += wk * b[2, 0]
                m21 += wk * b[2, 1]
                m22 += wk * b[2, 2]
                m23 += wk * b[2, 3]
            x = verts[v, 0]
            y = verts[v, 1]
            z = verts[v, 2]
            out_v[f, v, 0] = m00 * x + m01 * y + m02 * z + m03
            out_v[f, v, 1] = m10 * x + m11 * y + m12 * z + m13
            out_v[f, v, 2] = m20 * x + m21 * y + m22 * z + m23
            if do_normals:
                x = normals[v, 0]
                y = normals[v, 1]
                z = normals[v, 2]
                nx = m00 * x + m01 * y + m02 * z
                ny = m10 * x + m11 * y + m12 * z
                nz = m20 * x + m21 * y + m22 * z
                inv = 1.0 / max((nx * nx + ny * ny + nz * nz) ** 0.5, 1e-30)
                out_n[f, v, 0] = nx * inv
                out_n[f, v, 1] = ny * inv
                out_n[f, v, 2] = nz * inv


@njit(cache=True, nogil=True, fastmath=True)
def dqs(dq, idx, w, verts, normals, out_v, out_n, do_normals):
    """Dual-quaternion skinning.

    dq: (F, B, 8) unit dual quaternions (real w, x, y, z, dual w, x, y, z) of the rigid bone
    transforms; other arguments as :func:`lbs`. Each influence is sign-aligned with the first
    (antipodality), the blend is normalised, then applied as a rotation and a translation.
    """
    nf = dq.shape[0]
    nv = verts.shape[0]
    nk = idx.shape[1]
    for f in range(nf):
        for v in range(nv):
            r0 = r1 = r2 = r3 = 0.0
            d0 = d1 = d2 = d3 = 0.0
            p0 = dq[f, idx[v, 0]]
            for k in range(nk):
                wk = w[v, k]
                if wk == 0.0:
                    continue
                q = dq[f, idx[v, k]]
                if q[0] * p0[0] + q[1] * p0[1] + q[2] * p0[2] + q[3] * p0[3] < 0.0:
                    wk = -wk
                r0 += wk * q[0]
                r1 += wk * q[1]
                r2 += wk * q[2]
                r3 += wk * q[3]
                d0 += wk * q[4]
                d1 += wk * q[5]
                d2 += wk * q[6]
                d3 += wk * q[7]
            n = (r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3) ** 0.5
            inv = 1.0 / max(n, 1e-30)
            r0 *= inv
            r1 *= inv
            r2 *= inv
            r3 *= inv
            d0 *= inv
            d1 *= inv
            d2 *= inv
            d3 *= inv
            # translation t = 2 * (d * conj(r)).xyz
            tx = 2.0 * (-d0 * r1 + d1 * r0 - d2 * r3 + d3 * r2)
            ty = 2.0 * (-d0 * r2 + d1 * r3 + d2 * r0 - d3 * r1)
            tz = 2.0 * (-d0 * r3 - d1 * r2 + d2 * r1 + d3 * r0)
            # rotation matrix of r
            a00 = 1.0 - 2.0 * (r2 * r2 + r3 * r3)
            a01 = 2.0 * (r1 * r2 - r0 * r3)
            a02 = 2.0 * (r1 * r3 + r0 * r2)
            a10 = 2.0 * (r1 * r2 + r0 * r3)
            a11 = 1.0 - 2.0 * (r1 * r1 + r3 * r3)
            a12 = 2.0 * (r2 * r3 - r0 * r1)
            a20 = 2.0 * (r1 * r3 - r0 * r2)
            a21 = 2.0 * (r2 * r3 + r0 * r1)
            a22 = 1.0 - 2.0 * (r1 * r1 + r2 * r2)
            x = verts[v, 0]
            y = verts[v, 1]
            z = verts[v, 2]
            out_v[f, v, 0] = a00 * x + a01 * y + a02 * z + tx
            out_v[f, v, 1] = a10 * x + a11 * y + a12 * z + ty
            out_v[f, v, 2] = a20 * x + a21 * y + a22 * z + tz
            if do_normals:
                x = normals[v, 0]
                y = normals[v, 1]
                z = normals[v, 2]
                out_n[f, v, 0] = a00 * x + a01 * y + a02 * z
                out_n[f, v, 1] = a10 * x + a11 * y + a12 * z
                out_n[f, v, 2] = a20 * x + a21 * y + a22 * z


@njit(cache=True, nogil=True)
def skin_matrix_t(idx, w, verts, normals, at, ant, do_normals):
    """Fill the transposed skinning matrices for the matrix-product LBS (zeroed on entry).

    at: (4B, V), row 4b+c holds w_vb * (x, y, z, 1)_c; ant: (3B, V), row 3b+c holds w_vb * n_c.
    """
    nv = idx.shape[0]
    nk = idx.shape[1]
    for v in range(nv):
        for k in range(nk):
            wk = w[v, k]
            if wk == 0.0:
                continue
            b = idx[v, k]
            at[4 * b, v] += wk * verts[v, 0]
            at[4 * b + 1, v] += wk * verts[v, 1]
            at[4 * b + 2, v] += wk * verts[v, 2]
            at[4 * b + 3, v] += wk
            if do_normals:
                ant[3 * b, v] += wk * normals[v, 0]
                ant[3 * b + 1, v] += wk * normals[v, 1]
                ant[3 * b + 2, v] += wk * normals[v, 2]


# ------------------------------------------------------------------------------ text output


@njit(cache=True, nogil=True)
def format_fixed(values, decimals, out):
    """Write ``values (F, C)`` as text rows into ``out`` (uint8, at least F * C * 32 bytes):
    column ``c`` rounded to ``decimals[c]`` places (0..12), trailing zeros (and a bare point)
    removed, values separated by a space, rows by a newline. Returns the number of bytes
    written. Magnitudes must be below 1e9 (the caller formats larger ones itself)."""
    nf, nc = values.shape
    scales = np.empty(nc)
    for c in range(nc):
        scales[c] = 10.0 ** decimals[c]
    pos = 0
    digits = np.empty(32, dtype=np.uint8)
    for f in range(nf):
        for c in range(nc):
            v = values[f, c]
            dec = decimals[c]
            q = np.int64(np.round(abs(v) * scales[c]))
            if q != 0 and v < 0:
                out[pos] = 45  # '-'
                pos += 1
            # integer digits of q, least significant first
            n = 0
            while q > 0 or n <= dec:
                digits[n] = 48 + q % 10
                q //= 10
                n += 1
            # drop trailing zeros of the fraction
            first = 0
            while first < dec and digits[first] == 48:
                first += 1
            for k in range(n - 1, dec - 1, -1):
                out[pos] = digits[k]
                pos += 1
            if first < dec:
                out[pos] = 46  # '.'
                pos += 1
                for k in range(dec - 1, first - 1, -1):
                    out[pos] = digits[k]
                    pos += 1
            out[pos] = 32 if c < nc - 1 else 10
            pos += 1
    return pos
