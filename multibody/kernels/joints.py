"""Joints: coincidence, sliding and perpendicularity rows with their Jacobians, 3-D and planar
(multibody/joints.py; which rows each kind keeps: contracts/joint_kinds.py).
"""
from __future__ import annotations

import numpy as np

from .core import jit, rows, rows3
from .algebra import _dot3, _perp, dot, mv, rot2
from .markers import _jac, _marker2_angle, _marker2_point, _marker3_point, _marker3_triad


_PAIR_I = (0, 0, 1)                       # perpendicular triad pairs (a1⟂b2, a1⟂c2, b1⟂c2)


_PAIR_J = (1, 2, 2)


@jit
def _jrow(Jc, row, b, c, v, s):
    """Jc[row, body b's columns] += s v."""
    if b >= 0:
        for j in range(len(v)):
            Jc[row, c + j] += s * v[j]


@jit
def _jrow_vm(Jc, row, b, c, v, Jm, s):
    """Jc[row, body b's columns] += s vᵀ Jm."""
    if b >= 0:
        for j in range(Jm.shape[1]):
            acc = 0.0
            for i in range(len(v)):
                acc += v[i] * Jm[i, j]
            Jc[row, c + j] += s * acc


@jit
def _coincidence(phi, Jc, with_jac, row, d, b1, c1, r1, Jr1, b2, c2, r2, Jr2):
    """Rows r1 − r2 = 0 (d of them) of two marker points and their Jacobian; the next row."""
    for i in range(d):
        phi[row + i] = r1[i] - r2[i]
        if with_jac:
            _jrow(Jc, row + i, b1, c1, Jr1[i], 1.0)
            _jrow(Jc, row + i, b2, c2, Jr2[i], -1.0)
    return row + d


@jit
def _marker_jacobians(model, k1, k2, with_jac, wk):
    """Zeroed ∂r/∂x (3 x w) and ∂d_i/∂x (3 x 3 x w) of the markers k1, k2 (w = 7 + m of each
    one's body; 0 on the ground or without Φ_x), cut from the work vector wk (24 (7 + m_max)
    entries; views without owners, core.rows)."""
    w1 = 7 + model.mi[k1, 1] if with_jac and model.mi[k1, 0] >= 0 else 0
    w2 = 7 + model.mi[k2, 1] if with_jac and model.mi[k2, 0] >= 0 else 0
    wk[:12 * (w1 + w2)] = 0.0
    return (rows(wk, 0, 3, w1), rows(wk, 3 * w1, 3, w2), rows3(wk, 3 * (w1 + w2), 3, 3, w1),
            rows3(wk, 12 * w1 + 3 * w2, 3, 3, w2))


@jit
def _joints3(model, As, Gs, x, drive, phi, Jc, wk):
    """Coincidence r1 − r2, perpendicularity d1_i · d2_j, drive (c1·b2) cos θ_d − (b1·b2) sin θ_d;
    then |p|² − 1 of every body. The Jacobian rows go into Jc unless it is empty (wk: a work
    vector, _marker_jacobians)."""
    with_jac = Jc.shape[0] > 0
    ji = model.ji
    for j in range(ji.shape[0]):
        slides, driven, k1, k2, row, o, npairs = ji[j, 0], ji[j, 1], ji[j, 2], ji[j, 3], ji[j, 4], ji[j, 5], ji[j, 6]
        T1 = rows(model.jf, o, 3, 3)
        T2 = rows(model.jf, o + 9, 3, 3)
        Jr1, Jr2, Jd1, Jd2 = _marker_jacobians(model, k1, k2, with_jac, wk)
        b1, c1, r1 = _marker3_point(model, As, Gs, k1, x, Jr1)
        b2, c2, r2 = _marker3_point(model, As, Gs, k2, x, Jr2)
        use1, use2 = (6 if slides else 0) | (6 if driven else 0), 2 if driven else 0
        for k in range(npairs):                  # the triad rows the conditions below use
            use1 |= 1 << _PAIR_I[k]
            use2 |= 1 << _PAIR_J[k]
        d1 = _marker3_triad(model, As, Gs, k1, x, T1, Jd1, use1)
        d2 = _marker3_triad(model, As, Gs, k2, x, T2, Jd2, use2)
        if not slides:                           # r1 − r2 = 0
            row = _coincidence(phi, Jc, with_jac, row, 3, b1, c1, r1, Jr1, b2, c2, r2, Jr2)
        else:                                    # r2 − r1 stays along the axis a1
            dv = (r2[0] - r1[0], r2[1] - r1[1], r2[2] - r1[2])
            for i in (1, 2):
                phi[row] = _dot3(dv, d1[i])
                if with_jac:
                    _jrow_vm(Jc, row, b1, c1, dv, Jd1[i], 1.0)
                    _jrow_vm(Jc, row, b1, c1, d1[i], Jr1, -1.0)
                    _jrow_vm(Jc, row, b2, c2, d1[i], Jr2, 1.0)
                row += 1
        for k in range(npairs):
            a, bb = _PAIR_I[k], _PAIR_J[k]
            phi[row] = _dot3(d1[a], d2[bb])
            if with_jac:
                _jrow_vm(Jc, row, b1, c1, d2[bb], Jd1[a], 1.0)
                _jrow_vm(Jc, row, b2, c2, d1[a], Jd2[bb], 1.0)
            row += 1
        if driven:
            cs, sn = np.cos(drive[j]), np.sin(drive[j])
            phi[row] = _dot3(d1[2], d2[1]) * cs - _dot3(d1[1], d2[1]) * sn
            if with_jac:
                _jrow_vm(Jc, row, b1, c1, d2[1], Jd1[2], cs)
                _jrow_vm(Jc, row, b1, c1, d2[1], Jd1[1], -sn)
                _jrow_vm(Jc, row, b2, c2, d1[2], Jd2[1], cs)
                _jrow_vm(Jc, row, b2, c2, d1[1], Jd2[1], -sn)
            row += 1
    row = model.nc - model.bi.shape[0]
    for b in range(model.bi.shape[0]):
        c = model.bi[b, 0]
        p = x[c + 3:c + 7]
        phi[row + b] = p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3] - 1.0
        if with_jac:
            for i in range(4):
                Jc[row + b, c + 3 + i] = 2.0 * p[i]


@jit
def _joints2(model, x, drive, phi, Jc):
    """revolute: r1 = r2; prismatic: (r2 − r1)·n1 = 0 and θ2 − θ1 = θ0; fixed: r1 = r2 and
    θ2 − θ1 = θ0; a drive adds θ_d(t) to the angle condition. Jacobian rows as in _joints3."""
    with_jac = Jc.shape[0] > 0
    ji = model.ji
    for j in range(ji.shape[0]):
        slides, driven, k1, k2, row, o, angle = ji[j, 0], ji[j, 1], ji[j, 2], ji[j, 3], ji[j, 4], ji[j, 5], ji[j, 6]
        Jr1, Jr2 = _jac(model, k1, 2, 3, with_jac), _jac(model, k2, 2, 3, with_jac)
        b1, c1, r1 = _marker2_point(model, k1, x, Jr1)
        b2, c2, r2 = _marker2_point(model, k2, x, Jr2)
        a1, Ja1 = _marker2_angle(model, k1, x)
        a2, Ja2 = _marker2_angle(model, k2, x)
        if not slides:
            row = _coincidence(phi, Jc, with_jac, row, 2, b1, c1, r1, Jr1, b2, c2, r2, Jr2)
        else:                                    # r2 − r1 stays along the axis turning with marker 1
            n1 = mv(rot2(a1), _perp(model.jf[o:o + 2]))
            dv = r2 - r1
            phi[row] = dot(dv, n1)
            if with_jac:
                _jrow(Jc, row, b1, c1, Ja1, dot(dv, _perp(n1)))
                _jrow_vm(Jc, row, b1, c1, n1, Jr1, -1.0)
                _jrow_vm(Jc, row, b2, c2, n1, Jr2, 1.0)
            row += 1
        if angle or driven:
            phi[row] = a2 - a1 - (model.jf[o + 2] + (drive[j] if driven else 0.0))
            if with_jac:
                _jrow(Jc, row, b1, c1, Ja1, -1.0)
                _jrow(Jc, row, b2, c2, Ja2, 1.0)


@jit
def _joint_rows(tag, model, j):
    """First row and row count of joint j (the |p|² − 1 rows follow the joints in 3-D)."""
    ji = model.ji
    end = ji[j + 1, 4] if j + 1 < ji.shape[0] else model.nc - (0 if tag.ndim == 2 else model.bi.shape[0])
    return ji[j, 4], end - ji[j, 4]
