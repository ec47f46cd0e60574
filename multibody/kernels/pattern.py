"""The sparsity of the system by bodies: M is block-diagonal over the bodies, and each row of
Φ_x touches the coordinates of at most two bodies (a joint's) or one (a body's |p|² − 1).
Which bodies each constraint row touches, the rows on each body, the products of M and Φ_xᵀ
on those blocks, and an order of the rows that keeps Φ_x H⁻¹ Φ_xᵀ banded: with them the cost
of a residual and of a Newton solve grows with the bodies, not with n² (kernels/step.py).

M and Φ_x stay dense arrays (the Python side reads them whole), but only their blocks are
written and read: everything off the blocks stays zero from their allocation. The bodies write
their blocks of M whole (kernels/bodies.py); the joints add into Φ_x's rows, which are cleared
first (clear_jacobian).
"""
from __future__ import annotations

import numpy as np

from .core import jit
from .joints import _joint_rows


@jit
def row_bodies(tag, model):
    """rb (nc, 2): the bodies whose coordinates constraint row k involves (−1: none, i.e. the
    ground, or a joint's second marker on the same body as its first)."""
    nc, nb = model.nc, model.bi.shape[0]
    rb = np.full((nc, 2), -1, np.int64)
    for j in range(model.ji.shape[0]):
        r0, nrow = _joint_rows(tag, model, j)
        b1, b2 = model.mi[model.ji[j, 2], 0], model.mi[model.ji[j, 3], 0]
        if b2 == b1:
            b2 = -1
        for r in range(r0, r0 + nrow):
            rb[r, 0], rb[r, 1] = b1, b2
    if tag.ndim != 2:                            # |p|² − 1 of body b: row nc − nb + b
        for b in range(nb):
            rb[nc - nb + b, 0] = b
    return rb


@jit
def body_rows(nb, rb):
    """br (nb, r_max), nbr (nb): the constraint rows on body b in increasing order, and how many."""
    nbr = np.zeros(nb, np.int64)
    for k in range(rb.shape[0]):
        for s in range(2):
            if rb[k, s] >= 0:
                nbr[rb[k, s]] += 1
    r_max = 1
    for b in range(nb):
        r_max = max(r_max, nbr[b])
    br = np.empty((nb, r_max), np.int64)
    nbr[:] = 0
    for k in range(rb.shape[0]):
        for s in range(2):
            b = rb[k, s]
            if b >= 0:
                br[b, nbr[b]] = k
                nbr[b] += 1
    return br, nbr


@jit
def band_order(rb, br, nbr):
    """pos (nc): each row's place in a reverse Cuthill–McKee order of the rows' graph (rows
    adjacent when they touch a common body; Cuthill & McKee 1969, reversed as George 1971
    proposed), and hw, the half bandwidth of Φ_x H⁻¹ Φ_xᵀ in that order (the largest spread
    of the places of one body's rows). A chain keeps hw at about two joints' rows."""
    nc = rb.shape[0]
    deg = np.zeros(nc, np.int64)
    for k in range(nc):
        for s in range(2):
            if rb[k, s] >= 0:
                deg[k] += nbr[rb[k, s]]
    order = np.empty(nc, np.int64)
    seen = np.zeros(nc, np.bool_)
    done = 0
    while done < nc:                             # one breadth-first sweep per connected part
        start = -1                               # from its row of least degree
        for k in range(nc):
            if not seen[k] and (start < 0 or deg[k] < deg[start]):
                start = k
        seen[start] = True
        order[done] = start
        head = done
        done += 1
        while head < done:
            u = order[head]
            head += 1
            first = done
            for s in range(2):
                b = rb[u, s]
                if b < 0:
                    continue
                for kk in range(nbr[b]):
                    v = br[b, kk]
                    if not seen[v]:
                        seen[v] = True
                        order[done] = v
                        done += 1
            for i in range(first + 1, done):     # the new ones by increasing degree
                v = order[i]
                j = i - 1
                while j >= first and deg[order[j]] > deg[v]:
                    order[j + 1] = order[j]
                    j -= 1
                order[j + 1] = v
    pos = np.empty(nc, np.int64)
    for i in range(nc):
        pos[order[i]] = nc - 1 - i
    hw = 0
    for b in range(nbr.size):
        if nbr[b]:
            lo, hi = nc, -1
            for kk in range(nbr[b]):
                lo, hi = min(lo, pos[br[b, kk]]), max(hi, pos[br[b, kk]])
            hw = max(hw, hi - lo)
    return pos, hw


@jit
def clear_jacobian(tag, model, rb, Jc):
    """Zero each row's body blocks of Φ_x (nothing if Jc is empty)."""
    if Jc.shape[0] == 0:
        return
    nr = 3 if tag.ndim == 2 else 7
    for k in range(rb.shape[0]):
        for s in range(2):
            b = rb[k, s]
            if b >= 0:
                c, w = model.bi[b, 0], nr + model.bi[b, 1]
                for j in range(w):
                    Jc[k, c + j] = 0.0


@jit
def mass_times(tag, model, M, v, out):
    """out = M v, body block by body block."""
    nr = 3 if tag.ndim == 2 else 7
    for b in range(model.bi.shape[0]):
        c, w = model.bi[b, 0], nr + model.bi[b, 1]
        for i in range(w):
            s = 0.0
            for j in range(w):
                s += M[c + i, c + j] * v[c + j]
            out[c + i] = s


@jit
def add_jacobian_t_times(tag, model, rb, Jc, lam, r):
    """r += Φ_xᵀ λ over each row's body blocks."""
    nr = 3 if tag.ndim == 2 else 7
    for k in range(rb.shape[0]):
        lk = lam[k]
        for s in range(2):
            b = rb[k, s]
            if b >= 0:
                c, w = model.bi[b, 0], nr + model.bi[b, 1]
                for j in range(w):
                    r[c + j] += lk * Jc[k, c + j]


@jit
def jacobian_times(tag, model, rb, Jc, v):
    """Φ_x v over each row's body blocks."""
    nr = 3 if tag.ndim == 2 else 7
    out = np.zeros(rb.shape[0])
    for k in range(rb.shape[0]):
        for s in range(2):
            b = rb[k, s]
            if b >= 0:
                c, w = model.bi[b, 0], nr + model.bi[b, 1]
                for j in range(w):
                    out[k] += Jc[k, c + j] * v[c + j]
    return out
