"""The bodies' mass matrices and forces from the invariants, 3-D and planar side by side
(docs/theory.md section 4; multibody/flexible_body.py, multibody/planar.py).
"""
from __future__ import annotations

import numpy as np

from .core import _body_record, flat, jit, rows
from .algebra import (G_bar_into, _a_skew_into, _cross3, _dot3, _mat3v, _mv3, _mv4, _perp, dot, mm, mm_into, mv,
                      mv_into, put, rot2, rotation_into, vm_into)


# The 3-D kernels below cut their temporaries out of one work vector wk (body_work's size, from
# the caller, who holds it: views of it are made without owners, core.rows) instead of
# allocating them at each call, which cost numba an allocation, a free and an atomic
# reference count each, some twenty a residual.
@jit
def body_work(m):
    """The size of the work vector of the 3-D kernels of an m-mode body."""
    return m * m + 28 * m + 69


@jit
def _body3_moments(P0, I3, P1, P2q, s0, q, B, J):
    """S = s0 + I3 q (tuple), B_kl = P1[k,l] + qᵀP2[k,l] (9 x m, row 3k + l) and J = tr(P) I − P
    with P_kl = P0 + B_kl·q + P1[l,k]·q = ∫ρ u_k u_l (symmetrised); B, J into the given arrays."""
    m = q.size
    Iq = _mat3v(I3, q)
    S = (s0[0] + Iq[0], s0[1] + Iq[1], s0[2] + Iq[2])
    # B_kl[j] = P1[kl, j] + Σ_i q_i P2q[i, kl·m + j]
    for kl in range(9):
        for j in range(m):
            s = P1[kl, j]
            for i in range(m):
                s += q[i] * P2q[i, kl * m + j]
            B[kl, j] = s
    # P first, then J in its place
    for k in range(3):
        for l in range(3):
            s = P0[k, l]
            for j in range(m):
                s += (B[3 * k + l, j] + P1[3 * l + k, j]) * q[j]
            J[k, l] = s
    tr = J[0, 0] + J[1, 1] + J[2, 2]
    for k in range(3):
        for l in range(k + 1, 3):
            J[k, l] = J[l, k] = -0.5 * (J[k, l] + J[l, k])
        J[k, k] = tr - J[k, k]
    return S, B, J


@jit
def body3_mass(bf, o, m, A, q, wk):
    """The body's mass matrix in blocks M = [[m I, M_Rω, M_Rq], [·, J, m_ωf], [·, ·, M_qq]] in
    v = [Ṙ, ω̄, q̇], and the moments S, B of _body3_moments (wk: body_work)."""
    mass, s0, P0, I3, P1, P2q, Mqq, Wq, K, D, KG = _body_record(bf, o, m, 3, 3)
    return _body3_mass(mass, s0, P0, I3, P1, P2q, Mqq, A, q, wk)


@jit
def _body3_mass(mass, s0, P0, I3, P1, P2q, Mqq, A, q, wk):
    """body3_mass from the record's invariants; its blocks in wk[:15m + 18]."""
    m = q.size
    B, J = rows(wk, 0, 9, m), rows(wk, 9 * m, 3, 3)
    S = _body3_moments(P0, I3, P1, P2q, s0, q, B, J)[0]
    mwf = rows(wk, 9 * m + 9, 3, m)                         # m_ωf[a] = ε_abc B_bc
    for j in range(m):
        mwf[0, j] = B[5, j] - B[7, j]
        mwf[1, j] = B[6, j] - B[2, j]
        mwf[2, j] = B[1, j] - B[3, j]
    MRw, MRq = rows(wk, 12 * m + 9, 3, 3), rows(wk, 12 * m + 18, 3, m)
    _a_skew_into(MRw, A, S, -1.0)                           # M_Rω = −A[S]×
    mm_into(MRq, A, I3, 1.0)
    return mass, MRw, MRq, J, mwf, Mqq, S, B


@jit
def body3_terms(bf, o, m, A, q, w, qd, wk):
    """The body's mass matrix in blocks (body3_mass) and f = −Q_v − [0, 0, K q + D q̇] in
    v = [Ṙ, ω̄, q̇] (gravity: kernels/loads.py); in wk[:19m + 33] (body_work)."""
    mass, s0, P0, I3, P1, P2q, Mqq, Wq, K, D, KG = _body_record(bf, o, m, 3, 3)
    mass, MRw, MRq, J, mwf, Mqq, S, B = _body3_mass(mass, s0, P0, I3, P1, P2q, Mqq, A, q, wk)
    # Q_v,R = A(ω×(ω×S) + 2 ω×(I3 q̇))
    a, b = _cross3(w, _cross3(w, S)), _cross3(w, _mat3v(I3, qd))
    QvR = _mv3(A, (a[0] + 2.0 * b[0], a[1] + 2.0 * b[1], a[2] + 2.0 * b[2]))
    # Q_v,ω = ω×(Jω) + 2(ω tr(Q_uw) − Q_uwᵀ ω), Q_uw[k,l] = B_kl·q̇
    Quw, f, Wqd = flat(wk, 15 * m + 18, 9), flat(wk, 15 * m + 27, 6 + m), flat(wk, 16 * m + 33, 3 * m)
    mv_into(Quw, B, qd)
    trQ = Quw[0] + Quw[4] + Quw[8]
    wJw = _cross3(w, _mv3(J, w))
    for l in range(3):
        Qvw = wJw[l] + 2.0 * (w[l] * trQ - (Quw[l] * w[0] + Quw[3 + l] * w[1] + Quw[6 + l] * w[2]))
        f[l] = -QvR[l]
        f[3 + l] = -Qvw
    # Q_v,q = Σ_kl ω_k ω_l B_kl − |ω|² Σ_k B_kk + 2 Σ_a ω_a q̇ᵀ W_a
    vm_into(Wqd, qd, Wq)
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for j in range(m):
        Qvq = -w2 * (B[0, j] + B[4, j] + B[8, j]) + 2.0 * (w[0] * Wqd[j] + w[1] * Wqd[m + j] + w[2] * Wqd[2 * m + j])
        for k in range(3):
            Qvq += w[k] * (w[0] * B[3 * k, j] + w[1] * B[3 * k + 1, j] + w[2] * B[3 * k + 2, j])
        el = 0.0                                            # K q + D q̇
        for i in range(m):
            el += K[j, i] * q[i] + D[j, i] * qd[i]
        f[6 + j] = -Qvq - el
    return mass, MRw, MRq, J, mwf, Mqq, f


@jit
def body3_velocity_tangent(bf, o, m, A, q, w, qd, wk):
    """∂Q_v/∂v (v = [Ṙ, ω̄, q̇]; zero in Ṙ) in blocks [[C_Rω, C_Rq], [C_ωω, C_ωq], [C_qω, C_qq]]:
      C_Rω = A(ω Sᵀ + (ω·S) I − 2 S ωᵀ − 2[I3 q̇]×),   C_Rq = 2 A [ω]× I3
      C_ωω = [ω]× J − [Jω]× + 2(tr(Q_uw) I − Q_uwᵀ),   C_ωq[:, j] = 2(ω Σ_k B_kk[j] − Σ_k ω_k B_k·[j])
      C_qω[j, a] = Σ_l ω_l (B_al + B_la)[j] − 2ω_a Σ_k B_kk[j] + 2 (q̇ᵀ W_a)[j],   C_qq = 2 Σ_a ω_a W_aᵀ.
    In wk[:m² + 24m + 45] (body_work)."""
    mass, s0, P0, I3, P1, P2q, Mqq, Wq, K, D, KG = _body_record(bf, o, m, 3, 3)
    B, J = rows(wk, 0, 9, m), rows(wk, 9 * m, 3, 3)
    S = _body3_moments(P0, I3, P1, P2q, s0, q, B, J)[0]
    u = _mat3v(I3, qd)
    wS = _dot3(w, S)
    T, CRw, wI, CRq = rows(wk, 9 * m + 9, 3, 3), rows(wk, 9 * m + 18, 3, 3), rows(wk, 9 * m + 27, 3, m), \
        rows(wk, 12 * m + 27, 3, m)
    Quw, Cww, Cwq, Cqw = flat(wk, 15 * m + 27, 9), rows(wk, 15 * m + 36, 3, 3), rows(wk, 15 * m + 45, 3, m), \
        rows(wk, 18 * m + 45, m, 3)
    Cqq, Wqd = rows(wk, 21 * m + 45, m, m), flat(wk, m * m + 21 * m + 45, 3 * m)
    for k in range(3):
        for l in range(3):
            T[k, l] = w[k] * S[l] - 2.0 * S[k] * w[l] + (wS if k == l else 0.0)
    T[0, 1] += 2.0 * u[2]                                   # − 2[u]×
    T[0, 2] -= 2.0 * u[1]
    T[1, 2] += 2.0 * u[0]
    T[1, 0] -= 2.0 * u[2]
    T[2, 0] += 2.0 * u[1]
    T[2, 1] -= 2.0 * u[0]
    mm_into(CRw, A, T, 1.0)
    # [ω]× I3
    for j in range(m):
        c = _cross3(w, (I3[0, j], I3[1, j], I3[2, j]))
        wI[0, j], wI[1, j], wI[2, j] = 2.0 * c[0], 2.0 * c[1], 2.0 * c[2]
    mm_into(CRq, A, wI, 1.0)
    mv_into(Quw, B, qd)
    trQ = Quw[0] + Quw[4] + Quw[8]
    Jw = _mv3(J, w)
    for k in range(3):
        for l in range(3):                                  # ([ω]× J)_kl − ([Jω]×)_kl
            wJ = w[(k + 1) % 3] * J[(k + 2) % 3, l] - w[(k + 2) % 3] * J[(k + 1) % 3, l]
            Cww[k, l] = wJ + 2.0 * ((trQ if k == l else 0.0) - Quw[3 * l + k])
    Cww[0, 1] += Jw[2]
    Cww[0, 2] -= Jw[1]
    Cww[1, 2] += Jw[0]
    Cww[1, 0] -= Jw[2]
    Cww[2, 0] += Jw[1]
    Cww[2, 1] -= Jw[0]
    vm_into(Wqd, qd, Wq)
    for j in range(m):
        trB = B[0, j] + B[4, j] + B[8, j]
        for l in range(3):
            Cwq[l, j] = 2.0 * (w[l] * trB - (w[0] * B[l, j] + w[1] * B[3 + l, j] + w[2] * B[6 + l, j]))
        for a in range(3):
            s = -2.0 * w[a] * trB + 2.0 * Wqd[a * m + j]
            for l in range(3):
                s += w[l] * (B[3 * a + l, j] + B[3 * l + a, j])
            Cqw[j, a] = s
        for i in range(m):
            Cqq[j, i] = 2.0 * (w[0] * Wq[i, j] + w[1] * Wq[i, m + j] + w[2] * Wq[i, 2 * m + j])
    return CRw, CRq, Cww, Cwq, Cqw, Cqq


@jit
def _frames3(model, x, As, Gs):
    """A(p) (nb, 3, 3) and Ḡ(p) (nb, 3, 4) of every body into As, Gs, once per evaluation."""
    for b in range(model.bi.shape[0]):
        c = model.bi[b, 0]
        rotation_into(As[b], x[c + 3:c + 7])
        G_bar_into(Gs[b], x[c + 3:c + 7])


@jit
def _kinetic3(model, As, Gs, x, xd, wk):
    """Σ ½ vᵀ M_v v over the bodies, v = [Ṙ, ω̄, q̇] (ω̄ = 2Ḡṗ), M_v in the blocks of body3_mass:
    the kinetic energy ½ ẋᵀ (Lᵀ M_v L) ẋ without forming Lᵀ M_v L (wk: body_work)."""
    T = 0.0
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        e = c + 7 + m
        w = _mv4(Gs[b], xd[c + 3:c + 7])
        w = (2.0 * w[0], 2.0 * w[1], 2.0 * w[2])
        mass, MRw, MRq, J, mwf, Mqq, S, B = body3_mass(model.bf, model.bi[b, 2], m, As[b], x[c + 7:e], wk)
        qd = xd[c + 7:e]
        Rd = (xd[c], xd[c + 1], xd[c + 2])
        Jw, Mw = _mv3(J, w), _mv3(MRw, w)
        s = mass * _dot3(Rd, Rd) + 2.0 * _dot3(Rd, Mw) + _dot3(w, Jw)
        for j in range(m):
            s += 2.0 * qd[j] * (Rd[0] * MRq[0, j] + Rd[1] * MRq[1, j] + Rd[2] * MRq[2, j]
                                + w[0] * mwf[0, j] + w[1] * mwf[1, j] + w[2] * mwf[2, j])
            for i in range(m):
                s += qd[j] * Mqq[j, i] * qd[i]
        T += 0.5 * s
    return T


@jit
def _bodies3(model, As, Gs, x, xd, M, f, wk):
    """Lᵀ M L and Lᵀ f per body, L = diag(I, 2Ḡ, I) (ω̄ = 2Ḡṗ), into the system's M (each body's
    block whole) and f (wk: body_work)."""
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        A, G = As[b], Gs[b]
        e = c + 7 + m
        pd = xd[c + 3:c + 7]
        w = (2.0 * (G[0, 0] * pd[0] + G[0, 1] * pd[1] + G[0, 2] * pd[2] + G[0, 3] * pd[3]),
             2.0 * (G[1, 0] * pd[0] + G[1, 1] * pd[1] + G[1, 2] * pd[2] + G[1, 3] * pd[3]),
             2.0 * (G[2, 0] * pd[0] + G[2, 1] * pd[1] + G[2, 2] * pd[2] + G[2, 3] * pd[3]))
        mass, MRw, MRq, J, mwf, Mqq, fv = body3_terms(model.bf, model.bi[b, 2], m, A, x[c + 7:e], w, xd[c + 7:e], wk)
        JG = rows(wk, 19 * m + 33, 3, 4)
        mm_into(JG, J, G, 1.0)
        for i in range(3):
            for j in range(3):                   # M_RR = m I: every entry of the block is written
                M[c + i, c + j] = mass if i == j else 0.0
            for j in range(4):                   # M_Rp = M_Rω 2Ḡ
                v = 2.0 * (MRw[i, 0] * G[0, j] + MRw[i, 1] * G[1, j] + MRw[i, 2] * G[2, j])
                M[c + i, c + 3 + j] = v
                M[c + 3 + j, c + i] = v
            for j in range(m):
                M[c + i, c + 7 + j] = MRq[i, j]
                M[c + 7 + j, c + i] = MRq[i, j]
        for i in range(4):
            for j in range(4):                   # M_pp = 4 Ḡᵀ J Ḡ
                M[c + 3 + i, c + 3 + j] = 4.0 * (G[0, i] * JG[0, j] + G[1, i] * JG[1, j] + G[2, i] * JG[2, j])
            for j in range(m):                   # M_pq = 2 Ḡᵀ m_ωf
                v = 2.0 * (G[0, i] * mwf[0, j] + G[1, i] * mwf[1, j] + G[2, i] * mwf[2, j])
                M[c + 3 + i, c + 7 + j] = v
                M[c + 7 + j, c + 3 + i] = v
            f[c + 3 + i] = 2.0 * (G[0, i] * fv[3] + G[1, i] * fv[4] + G[2, i] * fv[5])
        put(M, c + 7, c + 7, Mqq, 1.0)
        for k in range(3):
            f[c + k] = fv[k]
        for j in range(m):
            f[c + 7 + j] = fv[6 + j]


@jit
def _body2_moments(I3, P1, P2q, s0, q):
    """S = s0 + I3 q and B_kl = P1[k,l] + qᵀP2[k,l] (rows xx, xy, yx, yy)."""
    S = mv(I3, q)
    S[0] += s0[0]
    S[1] += s0[1]
    m = q.size
    B = np.empty((4, m))
    for kl in range(4):
        for j in range(m):
            s = P1[kl, j]
            for i in range(m):
                s += q[i] * P2q[i, kl * m + j]
            B[kl, j] = s
    return S, B


@jit
def body2_terms(bf, o, m, A, q, thd, qd):
    """M(q) (3+m) and f = −Q_v − (K q + D q̇) in (R, θ, q) (gravity: kernels/loads.py)."""
    mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(bf, o, m, 2, 1)
    S, B = _body2_moments(I3, P1, P2q, s0, q)
    Bq, P1q = mv(B, q), mv(P1, q)
    AJS = mv(A, _perp(S))                                   # A J S
    M = np.zeros((3 + m, 3 + m))
    M[0, 0] = mass
    M[1, 1] = mass
    M[2, 2] = P0[0, 0] + Bq[0] + P1q[0] + P0[1, 1] + Bq[3] + P1q[3]     # P_xx + P_yy
    AI3 = mm(A, I3)
    for k in range(2):
        M[k, 2] = M[2, k] = AJS[k]
    for j in range(m):
        for k in range(2):
            M[k, 3 + j] = M[3 + j, k] = AI3[k, j]
        M[2, 3 + j] = M[3 + j, 2] = B[1, j] - B[2, j]      # B_xy − B_yx
    put(M, 3, 3, Mqq, 1.0)
    # Q_v,R = A(−θ̇² S + 2θ̇ J I3 q̇), Q_v,θ = 2θ̇ (B_xx + B_yy)·q̇, Q_v,q = −θ̇² (B_xx + B_yy) + 2θ̇ W q̇
    a = _perp(mv(I3, qd))
    for k in range(2):
        a[k] = -thd * thd * S[k] + 2 * thd * a[k]
    QvR = mv(A, a)
    trB = np.empty(m)
    for j in range(m):
        trB[j] = B[0, j] + B[3, j]
    f = np.empty(3 + m)
    f[0] = -QvR[0]
    f[1] = -QvR[1]
    f[2] = -2 * thd * dot(trB, qd)
    Wqd, Kq, Dqd = mv(W, qd), mv(K, q), mv(D, qd)
    for j in range(m):
        f[3 + j] = thd * thd * trB[j] - 2 * thd * Wqd[j] - Kq[j] - Dqd[j]
    return M, f


@jit
def body2_velocity_tangent(bf, o, m, A, q, thd, qd):
    """∂Q_v/∂(Ṙ, θ̇, q̇) (3+m square, zero in Ṙ): ∂Q_v,R = [A(−2θ̇ S + 2 J I3 q̇), 2θ̇ A J I3],
    ∂Q_v,θ = [2 (B_xx + B_yy)·q̇, 2θ̇ (B_xx + B_yy)], ∂Q_v,q = [−2θ̇ (B_xx + B_yy) + 2 W q̇, 2θ̇ W]."""
    mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(bf, o, m, 2, 1)
    S, B = _body2_moments(I3, P1, P2q, s0, q)
    C = np.zeros((3 + m, 3 + m))
    a = _perp(mv(I3, qd))
    Wqd = mv(W, qd)
    for k in range(2):
        C[k, 2] = A[k, 0] * (-2.0 * thd * S[0] + 2.0 * a[0]) + A[k, 1] * (-2.0 * thd * S[1] + 2.0 * a[1])
        for j in range(m):                                  # 2θ̇ A J I3, J I3 = [−I3_y; I3_x]
            C[k, 3 + j] = 2.0 * thd * (-A[k, 0] * I3[1, j] + A[k, 1] * I3[0, j])
    for j in range(m):
        trB = B[0, j] + B[3, j]
        C[2, 2] += 2.0 * trB * qd[j]
        C[2, 3 + j] = 2.0 * thd * trB
        C[3 + j, 2] = -2.0 * thd * trB + 2.0 * Wqd[j]
        for i in range(m):
            C[3 + j, 3 + i] = 2.0 * thd * W[j, i]
    return C


@jit
def _kinetic2(model, x, xd):
    """Σ ½ ẋ_bᵀ M_b ẋ_b over the planar bodies."""
    T = 0.0
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        e = c + 3 + m
        Mb = body2_terms(model.bf, model.bi[b, 2], m, rot2(x[c + 2]), x[c + 3:e], xd[c + 2], xd[c + 3:e])[0]
        T += 0.5 * dot(xd[c:e], mv(Mb, xd[c:e]))
    return T


@jit
def _bodies2(model, x, xd, M, f):
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        e = c + 3 + m
        Mb, fb = body2_terms(model.bf, model.bi[b, 2], m, rot2(x[c + 2]), x[c + 3:e], xd[c + 2], xd[c + 3:e])
        put(M, c, c, Mb, 1.0)
        for i in range(3 + m):
            f[c + i] = fb[i]


@jit
def _velocity_tangent(tag, model, b, x, xd, H, s, As, Gs, wk):
    """H += s ∂(−f)/∂ẋ of body b's quadratic velocity terms, in its own coordinates:
    Lᵀ (∂Q_v/∂v) L with L = diag(I, 2Ḡ, I) (planar: L = I). As, Gs: the frames at x (_frames3),
    wk: body_work."""
    c, m = model.bi[b, 0], model.bi[b, 1]
    if tag.ndim == 2:
        e = c + 3 + m
        C = body2_velocity_tangent(model.bf, model.bi[b, 2], m, rot2(x[c + 2]), x[c + 3:e], xd[c + 2], xd[c + 3:e])
        for i in range(3 + m):
            for j in range(3 + m):
                H[i, j] += s * C[i, j]
        return
    e = c + 7 + m
    A, G = As[b], Gs[b]
    w = _mv4(G, xd[c + 3:c + 7])
    w = (2.0 * w[0], 2.0 * w[1], 2.0 * w[2])
    CRw, CRq, Cww, Cwq, Cqw, Cqq = body3_velocity_tangent(model.bf, model.bi[b, 2], m, A, x[c + 7:e], w, xd[c + 7:e],
                                                          wk)
    o = m * m + 24 * m + 45
    CRp, CwG, CqG = rows(wk, o, 3, 4), rows(wk, o + 12, 3, 4), rows(wk, o + 24, m, 4)
    mm_into(CRp, CRw, G, 1.0)
    mm_into(CwG, Cww, G, 1.0)
    mm_into(CqG, Cqw, G, 1.0)
    for i in range(3):
        for j in range(4):
            H[i, 3 + j] += 2.0 * s * CRp[i, j]
        for j in range(m):
            H[i, 7 + j] += s * CRq[i, j]
    for i in range(4):
        for j in range(4):
            H[3 + i, 3 + j] += 4.0 * s * (G[0, i] * CwG[0, j] + G[1, i] * CwG[1, j] + G[2, i] * CwG[2, j])
        for j in range(m):
            H[3 + i, 7 + j] += 2.0 * s * (G[0, i] * Cwq[0, j] + G[1, i] * Cwq[1, j] + G[2, i] * Cwq[2, j])
    for i in range(m):
        for j in range(4):
            H[7 + i, 3 + j] += 2.0 * s * CqG[i, j]
        for j in range(m):
            H[7 + i, 7 + j] += s * Cqq[i, j]
