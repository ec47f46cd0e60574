"""The generalised-α steps (Arnold & Brüls 2007) with their iteration matrix, factorised by
bodies, and the one compiled entry `run` (multibody/generalized_alpha.py).
"""
from __future__ import annotations

import numpy as np

from .core import _body_record, _inverse, _model, _solve, entry, jit, kept, unowned
from .algebra import _amax, dot, lu_in_place, lu_solve, mv, put, put_t
from .band import band_lu, band_solve
from .bodies import _frames3, _velocity_tangent
from .joints import _joints2, _joints3
from .pattern import band_order, body_rows, jacobian_times, row_bodies
from .stiffening import _cases, _n_cases, _stiffening_sum
from .system import _energies_and_residual, _evaluate, work_arrays


SLOW = 6                                  # Newton updates after which a tangent counts as poor
# n + nc up to which the velocity projection solves its system densely: one LAPACK solve beats
# the block and band factors for one body (rigid: 6.2 against 7.4 µs, 4 modes: +3 µs), not for
# two (2 rigid links, n + nc = 26: 12 % slower dense; bench/RESULTS.md, chains at ρ∞ = 1)
DENSE_PROJECTION = 20


@jit
def _block_tangent(tag, model, x, xd, xdd, lam, M, Jc, s, ibp, br, nbr, pos, hw, Hlu, piv, wts, JT, Y, B, As, Gs, wk):
    """The analytic iteration matrix [[H, Φ_xᵀ], [Φ_x, 0]], H = M + s D + ibp K + s ∂(−f)/∂ẋ
    (s = γ'/β', ibp = 1/β'; K, D the modal blocks of the bodies' records), is block-
    diagonal in H: factorised by bodies. H_b' = H_b + w_b n_bᵀ n_b (3-D: n_b the Φ_x row of the
    body's |p|² − 1, which closes H_b's null direction along p; an augmented Lagrangian, it leaves
    the solution unchanged). By body b, on its coordinates (rows c_b ...) and its constraint rows
    br[b] (pattern.body_rows): Hlu, piv = the LU factors of H_b' (algebra.lu_in_place), JT = Φ_xᵀ,
    Y = H_b'⁻¹ Φ_xᵀ; B = the Schur complement
    Σ_b Φ_x,b Y_b, band-stored in the rows' places pos (pattern.band_order), LU-factorised.
    With s = ibp = 0, H = M: the factors of [[M, Φ_xᵀ], [Φ_x, 0]] (_project_velocity). As, Gs, wk: the
    work arrays of the last _evaluate, at x (system.work_arrays)."""
    nb = model.bi.shape[0]
    nr = 3 if tag.ndim == 2 else 7
    d, nw = (2, 1) if tag.ndim == 2 else (3, 3)
    nc = Jc.shape[0]
    B[:] = 0.0
    for b in range(nb):
        c, m = model.bi[b, 0], model.bi[b, 1]
        w = nr + m
        K, D = _body_record(model.bf, model.bi[b, 2], m, d, nw)[8:10]
        H = Hlu[c:c + w, :w]
        for i in range(w):
            for j in range(w):
                H[i, j] = M[c + i, c + j]
        for i in range(m):
            for j in range(m):
                H[nr + i, nr + j] += s * D[i, j] + K[i, j] * ibp
        if s != 0.0:
            _velocity_tangent(tag, model, b, x, xd, H, s, As, Gs, wk)
        if ibp != 0.0 and _n_cases(tag, model, b):   # λ_c lagged: K_t gets Σ λ_c K̂_G,c
            KGs = _stiffening_sum(tag, model, b, _cases(tag, model, b), x, xd, xdd, lam, Jc)
            for i in range(m):
                for j in range(m):
                    H[nr + i, nr + j] += KGs[i, j] * ibp
        if tag.ndim != 2:
            rn = nc - nb + b
            wts[b] = 0.25 * (H[3, 3] + H[4, 4] + H[5, 5] + H[6, 6]) / dot(Jc[rn, c + 3:c + 7], Jc[rn, c + 3:c + 7])
            for i in range(4):
                for j in range(4):
                    H[3 + i, 3 + j] += wts[b] * Jc[rn, c + 3 + i] * Jc[rn, c + 3 + j]
        lu_in_place(H, piv[c:c + w])
        rows = br[b, :nbr[b]]
        for i in range(w):
            for kk in range(rows.size):
                JT[c + i, kk] = Jc[rows[kk], c + i]
                Y[c + i, kk] = JT[c + i, kk]
        for kk in range(rows.size):              # Y = H'⁻¹ Φ_xᵀ
            lu_solve(H, piv[c:c + w], Y[c:c + w, kk])
        for ii in range(rows.size):              # Φ_x Y, body by body
            pi = pos[rows[ii]]
            for kk in range(rows.size):
                acc = 0.0
                for j in range(w):
                    acc += JT[c + j, ii] * Y[c + j, kk]
                B[pi, hw + pos[rows[kk]] - pi] += acc
    band_lu(B, hw)


@jit
def _block_solve(tag, model, Hlu, piv, wts, br, nbr, pos, hw, JT, Y, B, a, bb, y, z, dl):
    """(dx, dλ) of [[H, Φ_xᵀ], [Φ_x, 0]] [dx; dλ] = [a; bb] from _block_tangent's factors:
    y = H'⁻¹ (a + Σ_b n_bᵀ w_b bb_b), dλ = (Φ_x H'⁻¹ Φ_xᵀ)⁻¹ (Φ_x y − bb), dx = y − Y dλ.
    Work arrays: a (overwritten), y (n; returned as dx), z and dl (nc; dl returned)."""
    nb, nc = model.bi.shape[0], bb.size
    nr = 3 if tag.ndim == 2 else 7
    a2 = a
    if tag.ndim != 2:                            # n_b: the last of body b's rows, |p|² − 1
        for b in range(nb):
            c, rn, last = model.bi[b, 0], nc - nb + b, nbr[b] - 1
            for i in range(4):
                a2[c + 3 + i] += wts[b] * JT[c + 3 + i, last] * bb[rn]
    z[:] = 0.0                                   # Φ_x y − bb, in the band's order
    for b in range(nb):
        c, w = model.bi[b, 0], nr + model.bi[b, 1]
        for i in range(w):
            y[c + i] = a2[c + i]
        lu_solve(Hlu[c:c + w, :w], piv[c:c + w], y[c:c + w])
        for kk in range(nbr[b]):
            acc = 0.0
            for j in range(w):
                acc += JT[c + j, kk] * y[c + j]
            z[pos[br[b, kk]]] += acc
    for k in range(nc):
        z[pos[k]] -= bb[k]
    band_solve(B, hw, z)
    for k in range(nc):
        dl[k] = z[pos[k]]
    dx = y
    for b in range(nb):
        c, w = model.bi[b, 0], nr + model.bi[b, 1]
        for i in range(w):
            acc = 0.0
            for kk in range(nbr[b]):
                acc += Y[c + i, kk] * dl[br[b, kk]]
            dx[c + i] -= acc
    return dx, dl


@jit
def _project_velocity(proj, tag, model, rb, x, xd, drive, rate, M, Jc, br, nbr, pos, hw, Hlu, piv, wts, JT, Y, B,
                      As, Gs, wk):
    """With proj ON: ẋ ← ẋ + δ, δ the mass-orthogonal correction onto Φ_x ẋ + Φ_t = 0:
    [[M, Φ_xᵀ], [Φ_x, 0]] [δ; μ] = [0; −(Φ_x ẋ + Φ_t)] (Bayo & Ledesma 1996), Φ_t by a central
    difference in the drive angles θ_d ± ε θ̇_d. M, Φ_x of the last residual's iterate, factorised
    by blocks and band as the tangent (_block_tangent with H = M; its factors are formed anew
    at the next step's first iterate), or for n + nc ≤ DENSE_PROJECTION (one body) solved
    densely, which costs less there. The switch is tested here, not in the caller: numba
    prunes on it only in the function that takes it as an argument, not in code inlined from
    elsewhere. As, Gs, wk: work arrays (system.work_arrays)."""
    if proj.ndim != 2:
        return
    n, nc = x.size, Jc.shape[0]
    none = np.empty((0, n))
    pp, pm = np.empty(nc), np.empty(nc)
    eps = 1e-6
    dp, dm = drive + eps * rate, drive - eps * rate
    if tag.ndim == 2:
        _joints2(model, x, dp, pp, none)
        _joints2(model, x, dm, pm, none)
    else:
        _frames3(model, x, As, Gs)
        _joints3(model, As, Gs, x, dp, pp, none, wk)
        _joints3(model, As, Gs, x, dm, pm, none, wk)
    c = jacobian_times(tag, model, rb, Jc, xd)
    for i in range(nc):
        c[i] = -(c[i] + (pp[i] - pm[i]) / (2 * eps))
    if n + nc <= DENSE_PROJECTION:               # M, Φ_x are zero off their blocks
        A = np.zeros((n + nc, n + nc))
        put(A, 0, 0, M, 1.0)
        put_t(A, 0, n, Jc)
        put(A, n, 0, Jc, 1.0)
        rhs = np.zeros((n + nc, 1))
        for i in range(nc):
            rhs[n + i, 0] = c[i]
        d = _solve(A, rhs)[:n, 0]
    else:
        _block_tangent(tag, model, x, xd, np.zeros(n), np.zeros(nc), M, Jc, 0.0, 0.0, br, nbr, pos, hw, Hlu, piv,
                       wts, JT, Y, B, As, Gs, wk)   # ẍ, λ: unused without the stiffening term
        d = _block_solve(tag, model, Hlu, piv, wts, br, nbr, pos, hw, JT, Y, B, np.zeros(n), c, np.empty(n),
                         np.empty(nc), np.empty(nc))[0]
    for i in range(n):
        xd[i] += d[i]


# An update this small (relative to max(1, max |x|)) is round-off: nothing left to converge.
ROUNDOFF = 4.0 * np.finfo(np.float64).eps


@jit
def _converged(d, d_last, have_last, tol, du, du_last):
    """(stop, s): whether Newton may stop after an update du of relative size d (max norm; the
    update before: du_last, d_last), and the factor s of du that the updates still to come sum
    to. With θ = d/d_last, the contraction of the last two updates, they would leave an error
    of about θ/(1 − θ) d (a geometric series; Deuflhard's estimate, Hairer & Wanner, Solving
    ODEs II, section IV.8 (8.10)): the iteration stops once that is ≤ tol, without a further
    residual. The series' sum itself, s du with s = c/(1 − c) and c = du·du_last / |du_last|²
    the signed contraction along the last update (Aitken; |c| capped at θ, so |s du| stays
    within the estimate), is added by the caller: exact for a one-dimensional contraction, as
    the analytic tangent's on a linear spring (it lacks the spring's stiffness, so the
    updates alternate in sign). θ ≥ 1 (not contracting) never stops it, unless d is round-off."""
    if d <= ROUNDOFF:
        return True, 0.0
    if not have_last or d >= d_last:
        return False, 0.0
    theta = d / d_last
    if theta / (1.0 - theta) * d > tol:
        return False, 0.0
    c = dot(du, du_last) / dot(du_last, du_last)
    c = min(theta, max(-theta, c))
    return True, c / (1.0 - c)


EVALUATE, STEPS, HISTORY = 0, 1, 2


@entry
def run(tag, loads, proj, op, I, F, drives, rates, X, V, A, L, x0, xd0, xdd0, a0, lam0, par, max_iter,
        Sinv, state, its, last, M, f, phi, Jc, E, res):
    """The one compiled entry of the solver (the switches: see above); `op` picks the work.
    One entry instead of one per use: numba compiles every kernel below an entry into the
    entry's own machine code, so each further entry would compile _evaluate again.

    EVALUATE: N = len(X) states (rows of X, V, A = ẍ, L = λ, drives = θ_d): _evaluate of each
    into M, f, phi and Jc (unless empty), so they hold the last row's; the energies into E[k]
    (if E has 3 columns), max |Φ| into res[k]. Returns (N, 0).

    HISTORY: as EVALUATE with 3 columns of E, but only the energies and max |Φ| (no forces, no
    Φ_x; M, f, Jc, A, L unused): a run's history. Returns (N, 0).

    STEPS: k = len(drives) steps t -> t + h (Arnold & Brüls) from (x0, ẋ0, ẍ0, a0, λ0): the state
    after step i into rows i of X, V, L, its residual evaluations into its[i], the last ẍ and a
    into last[0], last[1]. Returns (steps done, max |r| of the failed step or of the last one).
    M (n x n) and Jc (nc x n) are the caller's work buffers, kept between calls so that a call
    costs no n² (the stepping only clears and writes their blocks: zero off them, as allocated).
    With proj ON (ρ∞ > 0.99) each accepted ẋ is projected onto the velocity constraint
    (_project_velocity; θ̇_d of the drives in `rates`): at ρ∞ = 1 the index-3 step leaves the
    normal velocity alternating ±v (the trapezoidal rule on Φ = 0), which feeds a 2h mode of ẍ
    and λ that grows until Newton fails; projected, the energy error stays at the O(h²) level
    of the first period (README, "What happens at the extremes").

    Tangent policy (state[0] = 0): the analytic S = [[M + K/β' + (γ'/β') (D + ∂(−f)/∂ẋ), Φ_xᵀ], [Φ_x, 0]]
    at the first iterate, K and D of the modal blocks, factorised by bodies
    (_block_tangent); if Newton needs more than SLOW updates, the finite-difference tangent at
    the current iterate takes over (dense, inverted into Sinv) and is kept for the next steps
    (state[0] = 1, modified Newton) until it too becomes slow. A failed step is retried once
    from the predictor with a fresh finite-difference tangent. Newton stops after the update
    whose error estimate meets tol (_converged): M, Φ_x in the buffers are those of the last
    residual's iterate, one update before the accepted state."""
    model = _model(I, F)
    # the caller's arrays, which it holds for the call, and the work arrays below (their owners
    # held by `kept` at the returns) are passed on without owners: no reference counting per call
    drives, rates, X, V, A, L, M, f, phi, Jc, E, res = (unowned(drives), unowned(rates), unowned(X), unowned(V),
                                                          unowned(A), unowned(L), unowned(M), unowned(f),
                                                          unowned(phi), unowned(Jc), unowned(E), unowned(res))
    rb_ = row_bodies(tag, model)
    As_, Gs_, wk_ = work_arrays(tag, model)
    rb, As, Gs, wk = unowned(rb_), unowned(As_), unowned(Gs_), unowned(wk_)
    if op == EVALUATE:
        M[:] = 0.0                               # off the blocks, which _evaluate leaves alone
        Jc[:] = 0.0
        r_ = np.empty(f.size)
        for k in range(X.shape[0]):
            _evaluate(tag, loads, model, rb, X[k], V[k], A[k], L[k], drives[k], M, f, phi, Jc, E[k], As, Gs, wk,
                      unowned(r_))
            res[k] = _amax(phi)
        kept(rb_, As_, Gs_, wk_, r_)
        return X.shape[0], 0.0
    if op == HISTORY:
        none_ = np.empty((0, X.shape[1]))
        for k in range(X.shape[0]):
            _energies_and_residual(tag, loads, model, X[k], V[k], drives[k], phi, E[k], As, Gs, wk, unowned(none_))
            res[k] = _amax(phi)
        kept(rb_, As_, Gs_, wk_, none_)
        return X.shape[0], 0.0
    h, am, af, gamma, beta, bp, gp, tol = par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7]
    n, nc = x0.size, lam0.size
    Sinv, last, its, state = unowned(Sinv), unowned(last), unowned(its), unowned(state)
    f_, phi_, S_, rhs_ = np.empty(n), np.empty(nc), np.empty((n + nc, n + nc)), np.empty(n + nc)
    f, phi, S, rhs = unowned(f_), unowned(phi_), unowned(S_), unowned(rhs_)
    C_ = np.empty((2, nc))                       # the solve's work and its dλ
    z, dl_w = unowned(C_[0]), unowned(C_[1])
    E, none = np.empty(0), np.empty((0, 0))
    nb = model.bi.shape[0]                       # the analytic tangent's factors (_block_tangent)
    br_, nbr_ = body_rows(nb, rb)
    pos_, hw = band_order(rb, br_, nbr_)
    br, nbr, pos = unowned(br_), unowned(nbr_), unowned(pos_)
    w_max = 1
    for b in range(nb):
        w_max = max(w_max, (3 if tag.ndim == 2 else 7) + model.bi[b, 1])
    Hlu_, piv_, wts_ = np.empty((n, w_max)), np.empty(n, np.int64), np.zeros(nb)
    JT_, Y_, B_ = np.empty((n, br.shape[1])), np.empty((n, br.shape[1])), np.empty((nc, 2 * hw + 1))
    Hlu, piv, wts, JT, Y, B = unowned(Hlu_), unowned(piv_), unowned(wts_), unowned(JT_), unowned(Y_), unowned(B_)
    # the steps' vectors: the last state, the predictor, the iterate, the update and the residual
    W_ = np.empty((12, n))
    xn, xdn, xddn, an, a, xd_p, x_p, dx_last, x, xd = (unowned(W_[0]), unowned(W_[1]), unowned(W_[2]),
                                                       unowned(W_[3]), unowned(W_[4]), unowned(W_[5]),
                                                       unowned(W_[6]), unowned(W_[7]), unowned(W_[8]), unowned(W_[9]))
    dx_w, r_w = unowned(W_[10]), unowned(W_[11])
    xn[:], xdn[:], xddn[:], an[:] = x0, xd0, xdd0, a0
    xdd_, lamn_, lam_ = np.empty(n), lam0.copy(), np.empty(nc)       # the Newton iterate: x, xd, xdd, lam
    xdd, lamn, lam = unowned(xdd_), unowned(lamn_), unowned(lam_)
    res = np.nan
    for step in range(drives.shape[0]):
        drive = drives[step]
        for i in range(n):                       # (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ẍ_{n+1} + α_f ẍ_n
            a[i] = (af * xddn[i] - am * an[i]) / (1 - am)
            xd_p[i] = xdn[i] + h * (1 - gamma) * an[i] + h * gamma * a[i]
            x_p[i] = xn[i] + h * xdn[i] + h * h * (0.5 - beta) * an[i] + h * h * beta * a[i]
        converged = False
        for attempt in range(2):
            # Newton from ẍ_{n+1} = ẍ_n (x, ẋ slaved: x = x_p + ẍ/β', ẋ = ẋ_p + (γ'/β') ẍ); the retry
            # from ẍ_{n+1} = 0, the predictor itself
            x[:], xd[:], lam[:] = x_p, xd_p, lamn
            xdd[:] = 0.0
            if attempt == 0:
                for i in range(n):
                    xdd[i] = xddn[i]
                    x[i] += xddn[i] / bp
                    xd[i] += gp / bp * xddn[i]
            else:
                state[0] = 1
            have = attempt == 0 and state[0] == 1    # a kept finite-difference tangent
            k0 = 0                                   # the iteration its tangent was formed at
            d_last = 0.0                             # the last update, max |Δx| / max(1, max |x|)
            for it in range(max_iter):
                r = _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, M, f, phi, Jc, E, As, Gs, wk, r_w)
                res = _amax(r)
                if not (res < np.inf and _amax(phi) < np.inf):
                    res = np.nan
                    break
                if not have or (state[0] == 0 and it - k0 == SLOW):
                    if state[0] == 0 and not have:   # analytic: K, D and the velocity terms, by blocks
                        _block_tangent(tag, model, x, xd, xdd, lam, M, Jc, gp / bp, 1.0 / bp, br, nbr, pos, hw,
                                       Hlu, piv, wts, JT, Y, B, As, Gs, wk)
                    else:                            # S = [[M + K_t/β' + (γ'/β') C_t, Φ_xᵀ], [Φ_x, 0]],
                        state[0] = 1                 # K_t, C_t by central differences of r in x, ẋ
                        S[:] = 0.0                   # (Φ_xᵀ λ does not depend on ẋ)
                        put(S, 0, 0, M, 1.0)
                        put_t(S, 0, n, Jc)
                        put(S, n, 0, Jc, 1.0)
                        Mw, fw, pw, Jw = np.zeros((n, n)), np.empty(n), np.empty(nc), np.zeros((nc, n))
                        for i in range(n):
                            xi, vi = x[i], xd[i]
                            dx, dv = 1e-7 * max(1.0, abs(xi)), 1e-7 * max(1.0, abs(vi))
                            x[i] = xi + dx
                            rp = _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, Mw, fw, pw, Jw, E, As, Gs,
                                           wk, np.empty(n))
                            x[i] = xi - dx
                            rm = _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, Mw, fw, pw, Jw, E, As, Gs,
                                           wk, np.empty(n))
                            x[i] = xi
                            xd[i] = vi + dv
                            vp = _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, Mw, fw, pw, none, E, As, Gs,
                                           wk, np.empty(n))
                            xd[i] = vi - dv
                            vn = _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, Mw, fw, pw, none, E, As, Gs,
                                           wk, np.empty(n))
                            xd[i] = vi
                            for k in range(n):
                                S[k, i] += (rp[k] - rm[k]) / (2 * dx) / bp + (gp / bp) * (vp[k] - vn[k]) / (2 * dv)
                        Sinv[:] = _inverse(S)
                    have = True
                    k0 = it
                for i in range(n):                   # the Newton update
                    rhs[i] = -r[i] / bp
                for i in range(nc):
                    rhs[n + i] = -phi[i]
                if state[0] == 0:
                    ddx, ddl = _block_solve(tag, model, Hlu, piv, wts, br, nbr, pos, hw, JT, Y, B, rhs[:n], rhs[n:],
                                            dx_w, z, dl_w)
                else:
                    d = mv(Sinv, rhs)
                    ddx, ddl = d[:n], d[n:]
                for i in range(n):
                    x[i] += ddx[i]
                    xd[i] += gp * ddx[i]
                    xdd[i] += bp * ddx[i]
                for i in range(nc):
                    lam[i] += bp * ddl[i]
                du = _amax(ddx) / max(1.0, _amax(x))
                stop, rest = _converged(du, d_last, it > 0, tol, ddx, dx_last)
                if stop:
                    for i in range(n):               # the updates to come, summed (_converged)
                        x[i] += rest * ddx[i]
                        xd[i] += rest * gp * ddx[i]
                        xdd[i] += rest * bp * ddx[i]
                    for i in range(nc):
                        lam[i] += rest * bp * ddl[i]
                    if state[0] == 1 and it - k0 > SLOW:
                        state[0] = 0                 # the kept tangent is stale: analytic again
                    converged = True
                    its[step] = it + 1
                    break
                d_last = du
                dx_last[:] = ddx
            if converged:
                break
        if not converged:
            kept(rb_, As_, Gs_, wk_, C_, f_, phi_, S_, rhs_, br_, nbr_, pos_, Hlu_, piv_, wts_, JT_, Y_, B_, W_, xdd_,
                 lamn_, lam_)
            return step, res
        if proj.ndim == 2:                       # (a call of twenty arrays costs ~0.3 µs even when it returns at once)
            _project_velocity(proj, tag, model, rb, x, xd, drive, rates[step], M, Jc, br, nbr, pos, hw, Hlu, piv,
                              wts, JT, Y, B, As, Gs, wk)
        ca = (1 - af) / (1 - am)
        for i in range(n):
            xn[i], xdn[i], xddn[i], an[i] = x[i], xd[i], xdd[i], a[i] + ca * xdd[i]
            X[step, i], V[step, i] = x[i], xd[i]
            last[0, i], last[1, i] = xddn[i], an[i]
        for i in range(nc):
            lamn[i] = lam[i]
            L[step, i] = lam[i]
    kept(rb_, As_, Gs_, wk_, C_, f_, phi_, S_, rhs_, br_, nbr_, pos_, Hlu_, piv_, wts_, JT_, Y_, B_, W_, xdd_, lamn_,
         lam_)
    return drives.shape[0], res


_NONE1, _NONE2, _NOINT = np.empty(0), np.empty((0, 0)), np.empty(0, np.int64)


def evaluate_args(sw, I, F, X, V, A, L, drives, M, f, phi, Jc, E, res):
    """The arguments of run(EVALUATE) with the system's switches sw (`switches`); unused ones empty."""
    return (*sw, EVALUATE, I, F, drives, _NONE2, X, V, A, L, _NONE1, _NONE1, _NONE1, _NONE1, _NONE1, _NONE1,
            0, _NONE2, _NOINT, _NOINT, _NONE2, M, f, phi, Jc, E, res)


def evaluate(*args):
    """run(EVALUATE) (arguments: evaluate_args)."""
    return run(*evaluate_args(*args))


def history(sw, I, F, X, V, drives, phi, E, res):
    """run(HISTORY): the energies E (N, 3) and max |Φ| res (N,) of the states X, V (phi: nc)."""
    n = X.shape[1]
    return run(*sw, HISTORY, I, F, drives, _NONE2, X, V, _NONE2, _NONE2, _NONE1, _NONE1, _NONE1, _NONE1, _NONE1,
               _NONE1, 0, _NONE2, _NOINT, _NOINT, _NONE2, np.empty((0, n)), _NONE1, phi, _NONE2, E, res)


def ga_steps(sw, I, F, drives, rates, x0, xd0, xdd0, a0, lam0, par, max_iter, Sinv, state, X, V, L, its, last, M, Jc):
    """run(STEPS) with the system's switches sw (`switches`); unused arguments empty."""
    return run(*sw, STEPS, I, F, drives, rates, X, V, _NONE2, L, x0, xd0, xdd0, a0, lam0, par, max_iter,
               Sinv, state, its, last, M, _NONE1, _NONE1, Jc, _NONE2, _NONE1)
