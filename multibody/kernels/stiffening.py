"""Geometric stiffening: the load-case factors λ_c of a body's state and −(Σ λ_c K̂_G,c) q
(multibody/flexible_body.py, docs/rom-format.md).
"""
from __future__ import annotations

import numpy as np

from .core import _body_record, _cases_at, _marker_record, _model, entry, jit
from .algebra import G_bar, _cross3, _dot3, _mv3, _mv4, _tmv3, dot, mv, rot2, rotation_matrix
from .markers import _local3
from .joints import _joint_rows
from .loads import FORCE, SPRING


@jit
def _stiffening_factors(tag, model, b, x, xd, xdd, lam, Jc, nc):
    """λ_c of body b's load cases (contracts.rom.load_case_names order): Aᵀ(R̈ − g), ω̄̇, ω_iω_j, then
    per interface the force and moment (body axes, about the marker point) of the joints there,
    −Φ_xᵀλ on the body's coordinates (needs Φ_x: zero without it), and of the constant forces
    and torques applied there (spring–dampers are left out)."""
    c, m = model.bi[b, 0], model.bi[b, 1]
    lc = np.zeros(max(nc, 12))                               # the 12 inertial ones are always written
    g = model.g
    if tag.ndim == 2:
        A = rot2(x[c + 2])
        for k in range(2):
            lc[k] = A[0, k] * (xdd[c] - g[0]) + A[1, k] * (xdd[c + 1] - g[1])
        lc[5] = xdd[c + 2]
        lc[11] = xd[c + 2] * xd[c + 2]
    else:
        A, G, p = rotation_matrix(x[c + 3:c + 7]), G_bar(x[c + 3:c + 7]), x[c + 3:c + 7]
        a = _tmv3(A, (xdd[c] - g[0], xdd[c + 1] - g[1], xdd[c + 2] - g[2]))
        al, w = _mv4(G, xdd[c + 3:c + 7]), _mv4(G, xd[c + 3:c + 7])
        for k in range(3):
            lc[k], lc[3 + k] = a[k], 2.0 * al[k]
        w0, w1, w2 = 2.0 * w[0], 2.0 * w[1], 2.0 * w[2]
        lc[6], lc[7], lc[8], lc[9], lc[10], lc[11] = w0 * w0, w0 * w1, w0 * w2, w1 * w1, w1 * w2, w2 * w2
    if nc <= 12:
        return lc[:nc]
    nr = 3 if tag.ndim == 2 else 7
    for j in range(model.ji.shape[0] if Jc.shape[0] > 0 else 0):
        for side in (2, 3):
            k = model.ji[j, side]
            grp = model.mi[k, 3]
            if model.mi[k, 0] != b or grp < 0:
                continue
            r0, nrow = _joint_rows(tag, model, j)
            Q = np.zeros(nr)                                  # −Φ_xᵀλ on (R, p) or (R, θ)
            for r in range(r0, r0 + nrow):
                for i in range(nr):
                    Q[i] -= Jc[r, c + i] * lam[r]
            o = 12 + 6 * grp
            if tag.ndim == 2:
                xl, Phi_t, phi_r = _marker_record(model.mf, model.mi[k, 2], m, 2, 1)
                u = mv(Phi_t, x[c + 3:c + 3 + m])
                u0, u1 = xl[0] + u[0], xl[1] + u[1]
                F0 = A[0, 0] * Q[0] + A[1, 0] * Q[1]
                F1 = A[0, 1] * Q[0] + A[1, 1] * Q[1]
                lc[o] += F0
                lc[o + 1] += F1
                lc[o + 5] += Q[2] - (u0 * F1 - u1 * F0)      # Q_θ = (ū × F̄)_z + T_z
            else:
                xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
                u = _local3(xl, Phi_t, x[c + 7:c + 7 + m])
                F = _tmv3(A, (Q[0], Q[1], Q[2]))
                s = 0.5 / (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
                n = _mv4(G, Q[3:7])
                uF = _cross3(u, F)
                for i in range(3):                            # n̄ = ū × F̄ + T̄
                    lc[o + i] += F[i]
                    lc[o + 3 + i] += s * n[i] - uF[i]
    for i in range(model.li.shape[0]):                      # constant forces and torques (world)
        kind, k, o = model.li[i, 0], model.li[i, 1], model.li[i, 3]
        grp = model.mi[k, 3]
        if kind == SPRING or model.mi[k, 0] != b or grp < 0:
            continue
        v = model.lf[o:o + 3]
        o = 12 + 6 * grp + (0 if kind == FORCE else 3)
        if tag.ndim == 2:
            if kind == FORCE:
                lc[o] += A[0, 0] * v[0] + A[1, 0] * v[1]
                lc[o + 1] += A[0, 1] * v[0] + A[1, 1] * v[1]
            else:
                lc[o + 2] += v[2]
        else:
            vb = _tmv3(A, v)
            for j in range(3):
                lc[o + j] += vb[j]
    return lc


@jit
def _cases(tag, model, b):
    """K̂_G (ncases, m, m) of body b's geometric stiffening cases (ncases = 0: none)."""
    d, nw = (2, 1) if tag.ndim == 2 else (3, 3)
    return _body_record(model.bf, model.bi[b, 2], model.bi[b, 1], d, nw)[10]


@jit
def _n_cases(tag, model, b):
    """How many geometric stiffening cases body b has (without cutting its record into views)."""
    d, nw = (2, 1) if tag.ndim == 2 else (3, 3)
    return int(model.bf[_cases_at(model.bi[b, 2], model.bi[b, 1], d, nw)])


@jit
def _stiffening_sum(tag, model, b, KG, x, xd, xdd, lam, Jc):
    """Σ_c λ_c K̂_G,c (m x m) of body b, whose cases KG are not empty."""
    m = model.bi[b, 1]
    S = np.zeros((m, m))
    lc = _stiffening_factors(tag, model, b, x, xd, xdd, lam, Jc, KG.shape[0])
    for cs in range(KG.shape[0]):
        if lc[cs] != 0.0:
            for i in range(m):
                for j in range(m):
                    S[i, j] += lc[cs] * KG[cs, i, j]
    return S


@entry
def load_factors(tag, I, F, b, x, xd, xdd, lam, Jc, nc):
    """λ_c of body b's first nc load cases (12 inertial, then 6 per loaded interface) at
    (x, ẋ, ẍ, λ) with the constraint Jacobian Jc."""
    return _stiffening_factors(tag, _model(I, F), b, x, xd, xdd, lam, Jc, nc)


@jit
def _stiffening(tag, model, x, xd, xdd, lam, Jc, f):
    """f_q −= (Σ_c λ_c K̂_G,c) q of every body with load cases, and the frame's rotation row its
    reciprocal (_reciprocal), from one product K̂_c q per case (the inertial ones' also give h)."""
    nr = 3 if tag.ndim == 2 else 7
    for b in range(model.bi.shape[0]):
        if _n_cases(tag, model, b):
            KG = _cases(tag, model, b)
            lc = _stiffening_factors(tag, model, b, x, xd, xdd, lam, Jc, KG.shape[0])
            c, m = model.bi[b, 0] + nr, KG.shape[1]
            q = x[c:c + m]
            h, Kq = _second_order(KG, q, xd[c:c + m])
            for cs in range(KG.shape[0]):
                if lc[cs] != 0.0:
                    v = Kq[cs] if cs < 12 else mv(KG[cs], q)
                    for i in range(m):
                        f[c + i] -= lc[cs] * v[i]
            _reciprocal(tag, model, b, h, x, xd, f)


# The reciprocal of the inertial cases in the frame's rotation row (Wallrapp and Schwertassek 1991:
# the cases as second-order invariants). Gravity's share of the acceleration factors,
# −(Aᵀg)_k K̂_k q, is −∂V_G/∂q of V_G = −gᵀA s₂, s₂,k = ½ qᵀK̂_k q the foreshortening's first moment:
# its torque s₂ × Aᵀg makes it a potential. The centrifugal force Σ_{i≤j} ω_iω_j K̂_ij q is
# −∂T_G/∂q of T_G = ½ ωᵀΔJω, ωᵀΔJω = −Σ_{i≤j} ω_iω_j qᵀK̂_ij q (ΔJ: _inertia_change): its Euler terms
# d/dt(ΔJω) + ω × ΔJω go into the rotation row but for ΔJω̇. So the swing's perturbations couple
# to the modes' by a skew (gyroscopic) velocity term, and E + T_G changes only by ∫ ωᵀΔJω̇ dt.
# Without the reciprocal, or with half of ΔJ̇ω (a workless pair), that coupling was not skew, and
# pairs of 64 stiffened modes of the pendulums grew at the bottom of the swing. ΔJω̇ is left out
# because with many fixed-interface modes the frame's rotation keeps an inertia as small as ΔJ
# (soft pendulum, 64 modes: J − m_ωf M_qq⁻¹ m_ωfᵀ = 1.1e-6 kg m², ΔJ = −1.1e-6 kg m²): in M it makes M
# indefinite, and lagged from the Newton iterate it stalls Newton.


@jit
def _inertia_change(h):
    """ΔJ (3 x 3) from h_c of the cases ω_iω_j, i ≤ j (6–11): ωᵀΔJω = −2 Σ λ_c h_c."""
    D = np.empty((3, 3))
    D[0, 0], D[1, 1], D[2, 2] = -2.0 * h[6], -2.0 * h[9], -2.0 * h[11]
    D[0, 1] = D[1, 0] = -h[7]
    D[0, 2] = D[2, 0] = -h[8]
    D[1, 2] = D[2, 1] = -h[10]
    return D


@jit
def _second_order(KG, q, qd):
    """(h, Kq) of the 12 inertial cases: h (2 x 12) their h_c = ½ qᵀK̂_c q and ḣ_c = q̇ᵀK̂_c q
    (K̂_c symmetric), Kq (12 x m) their K̂_c q."""
    h, Kq = np.zeros((2, 12)), np.zeros((12, q.size))
    for cs in range(min(12, KG.shape[0])):
        Kq[cs] = mv(KG[cs], q)
        h[0, cs] = 0.5 * dot(q, Kq[cs])
        h[1, cs] = dot(qd, Kq[cs])
    return h, Kq


@jit
def _reciprocal(tag, model, b, h, x, xd, f):
    """f of body b's rotation row += s₂ × Aᵀg − ΔJ̇ω − ω × ΔJω (the comment above; h of
    _second_order), through δθ̄ = 2Ḡ δp in 3-D."""
    c = model.bi[b, 0]
    g = model.g
    if tag.ndim == 2:
        A = rot2(x[c + 2])
        ag0 = A[0, 0] * g[0] + A[1, 0] * g[1]
        ag1 = A[0, 1] * g[0] + A[1, 1] * g[1]
        f[c + 2] += h[0, 0] * ag1 - h[0, 1] * ag0 + 2.0 * h[1, 11] * xd[c + 2]    # ΔJ̇_zz = −2ḣ_zz
        return
    p = x[c + 3:c + 7]
    A, G = rotation_matrix(p), G_bar(p)
    w = _mv4(G, xd[c + 3:c + 7])
    w = (2.0 * w[0], 2.0 * w[1], 2.0 * w[2])
    Jd = _mv3(_inertia_change(h[1]), w)               # ΔJ̇ω
    Jw = _cross3(w, _mv3(_inertia_change(h[0]), w))   # ω × ΔJω
    ng = _cross3((h[0, 0], h[0, 1], h[0, 2]), _tmv3(A, g))
    n = (ng[0] - Jd[0] - Jw[0], ng[1] - Jd[1] - Jw[1], ng[2] - Jd[2] - Jw[2])
    for i in range(4):
        f[c + 3 + i] += 2.0 * (G[0, i] * n[0] + G[1, i] * n[1] + G[2, i] * n[2])


@jit
def _stiffening_energy(tag, model, x, xd):
    """(T_G, V_G) summed over the bodies with load cases: ½ ω̄ᵀΔJω̄ of the centrifugal cases and
    −gᵀA s₂ of gravity's share (the comment above)."""
    T, V = 0.0, 0.0
    g = model.g
    for b in range(model.bi.shape[0]):
        if not _n_cases(tag, model, b):
            continue
        KG = _cases(tag, model, b)
        c, m = model.bi[b, 0], model.bi[b, 1]
        if tag.ndim == 2:
            h = _second_order(KG, x[c + 3:c + 3 + m], xd[c + 3:c + 3 + m])[0]
            A = rot2(x[c + 2])
            T -= h[0, 11] * xd[c + 2] * xd[c + 2]
            V -= g[0] * (A[0, 0] * h[0, 0] + A[0, 1] * h[0, 1]) + g[1] * (A[1, 0] * h[0, 0] + A[1, 1] * h[0, 1])
        else:
            p = x[c + 3:c + 7]
            h = _second_order(KG, x[c + 7:c + 7 + m], xd[c + 7:c + 7 + m])[0]
            w = _mv4(G_bar(p), xd[c + 3:c + 7])
            w = (2.0 * w[0], 2.0 * w[1], 2.0 * w[2])
            T += 0.5 * _dot3(w, _mv3(_inertia_change(h[0]), w))
            V -= _dot3(g, _mv3(rotation_matrix(p), (h[0, 0], h[0, 1], h[0, 2])))
    return T, V
