"""Markers: the world position of a body point, its triad and their Jacobians, 3-D and planar
(multibody/markers.py).
"""
from __future__ import annotations

import numpy as np

from .core import _marker_record, entry, jit
from .algebra import _cross3, _d_rotate_into, _mat3v, _mm_into, _mv3, _perp, dot, mm, mv, put, rot2


@entry
def marker_position(xl, Phi_t, R, A, q):
    """r = R + A (x̄ + Φ_t q) (3-D and planar)."""
    u = mv(Phi_t, q)
    for k in range(xl.size):
        u[k] += xl[k]
    r = mv(A, u)
    for k in range(xl.size):
        r[k] += R[k]
    return r


@jit
def _local3(xl, Phi, q):
    """x̄ + Φ q (3-vector) as a tuple."""
    u = _mat3v(Phi, q)
    return (xl[0] + u[0], xl[1] + u[1], xl[2] + u[2])


@jit
def _jac(model, k, rows, nr, want):
    """Zeros for ∂(·)/∂(its body's coordinates) of marker k (nr rigid ones), or rows x 0 if not
    wanted or on the ground (no coordinates)."""
    return np.zeros((rows, nr + model.mi[k, 1] if want and model.mi[k, 0] >= 0 else 0))


@jit
def _triad_jac(model, k, nr, want):
    """Zeros for ∂d_i/∂(its body's coordinates) of marker k's triad (3 x 3 x (nr + m)), or 3 x 3 x 0
    (not wanted, or on the ground)."""
    return np.zeros((3, 3, nr + model.mi[k, 1] if want and model.mi[k, 0] >= 0 else 0))


@jit
def _marker3_point(model, As, Gs, k, x, Jr):
    """Body, its coordinate offset and r (a 3-tuple); ∂r/∂(R, p, q) = [I, ∂(A u)/∂p, A Φ_t] into Jr
    (zeros of _jac; skipped if it has no columns)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
    if b < 0:
        return b, 0, (xl[0], xl[1], xl[2])
    c = model.bi[b, 0]
    A = As[b]
    u = _local3(xl, Phi_t, x[c + 7:c + 7 + m])
    if Jr.shape[1] > 0:
        for i in range(3):
            Jr[i, i] = 1.0
        _d_rotate_into(Jr, x[c + 3:c + 7], A, Gs[b], u)
        _mm_into(Jr, 7, A, Phi_t, 1.0)
    Au = _mv3(A, u)
    return b, c, (x[c] + Au[0], x[c + 1] + Au[1], x[c + 2] + Au[2])


@jit
def _triad_row(A, th, T, i):
    """d̃ = t + θ × t and A d̃ (3-tuples) of the triad row t = T[i]."""
    t = (T[i, 0], T[i, 1], T[i, 2])
    tt = _cross3(th, t)
    dt = (t[0] + tt[0], t[1] + tt[1], t[2] + tt[2])
    return dt, _mv3(A, dt)


@jit
def _marker3_triad(model, As, Gs, k, x, T, Jd, use):
    """Directions d_k = A (t_k + θ × t_k), θ = Φ_r q, of the body-frame triad rows t_k (ground:
    the world triad T), as a tuple of three 3-tuples; ∂d_k/∂(R, p, q) = [0, ∂(A d̃_k)/∂p, −A [t_k]× Φ_r]
    into Jd[k] (3 x 3 x w, skipped if w = 0) for the rows k with bit k of `use` set."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    if b < 0:
        return ((T[0, 0], T[0, 1], T[0, 2]), (T[1, 0], T[1, 1], T[1, 2]), (T[2, 0], T[2, 1], T[2, 2]))
    xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
    c = model.bi[b, 0]
    A = As[b]
    th = _mat3v(Phi_r, x[c + 7:c + 7 + m])
    dt0, d0 = _triad_row(A, th, T, 0)
    dt1, d1 = _triad_row(A, th, T, 1)
    dt2, d2 = _triad_row(A, th, T, 2)
    if Jd.shape[2] > 0:
        G, p = Gs[b], x[c + 3:c + 7]
        dts = (dt0, dt1, dt2)
        for i in range(3):
            if not (use >> i) & 1:
                continue
            _d_rotate_into(Jd[i], p, A, G, dts[i])
            t0, t1, t2 = T[i, 0], T[i, 1], T[i, 2]
            for l in range(3):                   # −A [t]× Φ_r, row l of A[t]× as scalars
                a0 = A[l, 1] * t2 - A[l, 2] * t1
                a1 = A[l, 2] * t0 - A[l, 0] * t2
                a2 = A[l, 0] * t1 - A[l, 1] * t0
                for j in range(m):
                    Jd[i, l, 7 + j] = -(a0 * Phi_r[0, j] + a1 * Phi_r[1, j] + a2 * Phi_r[2, j])
    return (d0, d1, d2)


@jit
def _marker3_rotation_jacobian(model, As, Gs, k):
    """∂π/∂(R, p, q) of the virtual rotation δπ = A (2Ḡ δp + Φ_r δq) (world)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)[2]
    Jp = np.zeros((3, 7 + m))
    _mm_into(Jp, 3, As[b], Gs[b], 2.0)
    _mm_into(Jp, 7, As[b], Phi_r, 1.0)
    return Jp


@jit
def _marker_point(tag, model, As, Gs, k, x, Jr):
    """r of marker k, 3-D or planar (an array)."""
    if tag.ndim == 2:
        return _marker2_point(model, k, x, Jr)[2]
    return np.array(_marker3_point(model, As, Gs, k, x, Jr)[2])


@jit
def _marker2_point(model, k, x, Jr):
    """Body, offset and r = R + A(θ)(x̄ + Φ_t q); ∂r/∂(R, θ, q) = [I, A J u, A Φ_t] into Jr
    (as in _marker3_point)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    xl, Phi_t, phi_r = _marker_record(model.mf, model.mi[k, 2], m, 2, 1)
    if b < 0:
        return b, 0, xl.copy()
    c = model.bi[b, 0]
    A = rot2(x[c + 2])
    u = mv(Phi_t, x[c + 3:c + 3 + m])
    u[0] += xl[0]
    u[1] += xl[1]
    if Jr.shape[1] > 0:
        Jr[0, 0] = 1.0
        Jr[1, 1] = 1.0
        AJu = mv(A, _perp(u))
        Jr[0, 2], Jr[1, 2] = AJu[0], AJu[1]
        put(Jr, 0, 3, mm(A, Phi_t), 1.0)
    r = mv(A, u)
    r[0] += x[c]
    r[1] += x[c + 1]
    return b, c, r


@jit
def _marker2_angle(model, k, x):
    """θ + φ_r·q and its gradient [0, 0, 1, φ_r] (ground: 0)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    xl, Phi_t, phi_r = _marker_record(model.mf, model.mi[k, 2], m, 2, 1)
    Ja = np.zeros(3 + m)
    if b < 0:
        return 0.0, Ja
    c = model.bi[b, 0]
    Ja[2] = 1.0
    for j in range(m):
        Ja[3 + j] = phi_r[0, j]
    return x[c + 2] + dot(phi_r[0], x[c + 3:c + 3 + m]), Ja
