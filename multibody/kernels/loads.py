"""Applied loads and gravity: forces, torques, spring–dampers, gravity on every body, and the
potential energy (multibody/forces.py; gravity's potential −g·(m R + A S)).
"""
from __future__ import annotations

import numpy as np

from .core import _body_record, jit
from .algebra import _cross3, _mat3v, _perp, _tmv3, axpy, dot, mv, rot2, vm
from .markers import (_jac, _marker2_angle, _marker2_point, _marker3_point, _marker3_rotation_jacobian,
                      _marker_point)


FORCE, TORQUE, SPRING = 0, 1, 2                             # loads


@jit
def _spring(par, xd, f, b1, c1, r1, J1, b2, c2, r2, J2):
    """f = k (l − l0) + c l̇ along e = (r2 − r1)/l, l̇ = e·(ṙ2 − ṙ1); Q = −f (∂l/∂x)ᵀ."""
    e = r2 - r1
    length = np.sqrt(dot(e, e))
    for i in range(e.size):
        e[i] = e[i] / length if length > 0 else 0.0
    rate = 0.0
    if b1 >= 0:
        rate -= dot(e, mv(J1, xd[c1:c1 + J1.shape[1]]))
    if b2 >= 0:
        rate += dot(e, mv(J2, xd[c2:c2 + J2.shape[1]]))
    force = par[0] * (length - par[2]) + par[1] * rate
    if b1 >= 0:
        axpy(force, vm(e, J1), f[c1:c1 + J1.shape[1]])
    if b2 >= 0:
        axpy(-force, vm(e, J2), f[c2:c2 + J2.shape[1]])


@jit
def _loads3(loads, model, As, Gs, x, xd, f):
    """Q = (∂r/∂x)ᵀ F of a force, (∂π/∂x)ᵀ T of a torque, and the spring–dampers (compiled
    only when `loads` is WITH_SPRINGS)."""
    li = model.li
    for i in range(li.shape[0]):
        kind, k1, k2, o = li[i, 0], li[i, 1], li[i, 2], li[i, 3]
        if kind == FORCE:
            Jr = _jac(model, k1, 3, 7, True)
            b, c, r = _marker3_point(model, As, Gs, k1, x, Jr)
            if b >= 0:
                axpy(1.0, vm(model.lf[o:o + 3], Jr), f[c:c + Jr.shape[1]])
        elif kind == TORQUE:
            if model.mi[k1, 0] >= 0:
                Jp = _marker3_rotation_jacobian(model, As, Gs, k1)
                c = model.bi[model.mi[k1, 0], 0]
                axpy(1.0, vm(model.lf[o:o + 3], Jp), f[c:c + Jp.shape[1]])
        elif loads.ndim == 3:
            J1, J2 = _jac(model, k1, 3, 7, True), _jac(model, k2, 3, 7, True)
            b1, c1, r1 = _marker3_point(model, As, Gs, k1, x, J1)
            b2, c2, r2 = _marker3_point(model, As, Gs, k2, x, J2)
            _spring(model.lf[o:o + 3], xd, f, b1, c1, np.array(r1), J1, b2, c2, np.array(r2), J2)


@jit
def _body_potential(g, mass, s0, I3, K, R, A, q):
    """Gravity −g·(m R + A S), S = s0 + I3 q, and elastic ½ qᵀ K q."""
    V = -mass * dot(g, R)
    for k in range(s0.size):
        Sk = s0[k]
        for j in range(q.size):
            Sk += I3[k, j] * q[j]
        for i in range(s0.size):
            V -= g[i] * A[i, k] * Sk
    U = 0.0
    for i in range(q.size):
        for j in range(q.size):
            U += 0.5 * q[i] * K[i, j] * q[j]
    return V, U


@jit
def _load_potential(loads, kind, par, r1, r2):
    """−F·r of a constant force (at r1), ½ k (l − l0)² of a spring; torques: not conservative."""
    if kind == FORCE:
        return -dot(r1, par)                    # planar: F_x, F_y
    if loads.ndim == 3 and kind == SPRING:
        d = r2 - r1
        return 0.5 * par[0] * (np.sqrt(dot(d, d)) - par[2]) ** 2
    return 0.0


@jit
def _potential(tag, loads, model, As, Gs, x):
    """(potential, elastic) energy: gravity and ½ qᵀ K q of every body, then the loads' potential
    (As, Gs: the 3-D bodies' frames, _frames3; planar: unused)."""
    d, nw, nr = (2, 1, 3) if tag.ndim == 2 else (3, 3, 7)
    V, U = 0.0, 0.0
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(model.bf, model.bi[b, 2], m, d, nw)
        A = rot2(x[c + 2]) if tag.ndim == 2 else As[b]
        v, u = _body_potential(model.g, mass, s0, I3, K, x[c:c + d], A, x[c + nr:c + nr + m])
        V, U = V + v, U + u
    if loads.ndim < 2:                       # no loads: compiled without them
        return V, U
    li = model.li
    none = np.zeros((d, 0))
    for i in range(li.shape[0]):
        r1 = _marker_point(tag, model, As, Gs, li[i, 1], x, none)
        r2 = _marker_point(tag, model, As, Gs, li[i, 2], x, none) if li[i, 2] >= 0 else r1
        V += _load_potential(loads, li[i, 0], model.lf[li[i, 3]:li[i, 3] + 3], r1, r2)
    return V, U


@jit
def _loads2(loads, model, x, xd, f):
    """As _loads3, in the plane."""
    li = model.li
    for i in range(li.shape[0]):
        kind, k1, k2, o = li[i, 0], li[i, 1], li[i, 2], li[i, 3]
        if kind == FORCE:
            Jr = _jac(model, k1, 2, 3, True)
            b, c, r = _marker2_point(model, k1, x, Jr)
            if b >= 0:
                axpy(1.0, vm(model.lf[o:o + 2], Jr), f[c:c + Jr.shape[1]])
        elif kind == TORQUE:                     # δπ = δθ + φ_r δq
            b = model.mi[k1, 0]
            if b >= 0:
                a, Ja = _marker2_angle(model, k1, x)
                c = model.bi[b, 0]
                axpy(model.lf[o + 2], Ja, f[c:c + Ja.size])
        elif loads.ndim == 3:
            J1, J2 = _jac(model, k1, 2, 3, True), _jac(model, k2, 2, 3, True)
            b1, c1, r1 = _marker2_point(model, k1, x, J1)
            b2, c2, r2 = _marker2_point(model, k2, x, J2)
            _spring(model.lf[o:o + 3], xd, f, b1, c1, r1, J1, b2, c2, r2, J2)


@jit
def _gravity3(model, As, Gs, x, f):
    """Gravity on every 3-D body, −∂V/∂x of V = −g·(m R + A S(q)), S = s0 + I3 q (docs/theory.md
    (4.8)): in v = [Ṙ, ω̄, q̇] it is [m g, S × Aᵀg, I3ᵀ Aᵀg], and Lᵀ of it (L = diag(I, 2Ḡ, I)) in x."""
    g = model.g
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(model.bf, model.bi[b, 2], m, 3, 3)
        A, G = As[b], Gs[b]
        gb = _tmv3(A, g)
        Iq = _mat3v(I3, x[c + 7:c + 7 + m])
        Sg = _cross3((s0[0] + Iq[0], s0[1] + Iq[1], s0[2] + Iq[2]), gb)
        for k in range(3):
            f[c + k] += mass * g[k]
        for i in range(4):
            f[c + 3 + i] += 2.0 * (G[0, i] * Sg[0] + G[1, i] * Sg[1] + G[2, i] * Sg[2])
        for j in range(m):
            f[c + 7 + j] += gb[0] * I3[0, j] + gb[1] * I3[1, j] + gb[2] * I3[2, j]


@jit
def _gravity2(model, x, f):
    """Gravity on every planar body in (R, θ, q): [m g, (A J S)·g, (Aᵀg)ᵀ I3], as _gravity3."""
    g = model.g
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(model.bf, model.bi[b, 2], m, 2, 1)
        A = rot2(x[c + 2])
        S = mv(I3, x[c + 3:c + 3 + m])
        S[0] += s0[0]
        S[1] += s0[1]
        f[c] += mass * g[0]
        f[c + 1] += mass * g[1]
        f[c + 2] += dot(mv(A, _perp(S)), g)
        I3g = vm(vm(g, A), I3)
        for j in range(m):
            f[c + 3 + j] += I3g[j]
