"""The solver's inner loop as compiled kernels: body terms from the invariants, markers,
joints, loads, the assembled system and the generalised-α steps, on flat arrays.

The Python classes (FlexibleBody, Marker, Joint, the loads, System, PlanarSystem) hold a
scene's data and pack it once into two flat arrays (I, F) (`pack`); everything evaluated per
step is a function here. Compiled by numba (`@njit(cache=True)`) when it is importable; else
the same source runs as Python with numpy for the modal-size products (same results, slower).

Written for the compiler: loops and scalar 3-vector code instead of numpy array expressions,
whose generic broadcasting code costs numba ~1000 lines of LLVM IR each (compile time) and an
allocation plus checks per use (run time); 3-vectors are tuples (registers, not the heap).
Modal-size products go through mv/vm/mm/dot (loops when compiled, np.dot otherwise).
All compiled code is in this one file on purpose: numba's cache only notices edits to the
file that defines a function, so kernels calling each other across files could run stale code.

Equations: 3-D bodies flexible_body.py, coordinates system.py, markers markers.py, joints
joints.py, planar planar.py, loads forces.py, the step generalized_alpha.py.
"""
from __future__ import annotations

import time
from collections import namedtuple

import numpy as np

try:                                      # compiled code behind the same API (docs/design.md section 1)
    from numba import njit as _njit

    def entry(f):
        """A kernel called from Python."""
        return _njit(cache=True, nogil=True, error_model="numpy")(f)

    def jit(f):
        """A kernel called only from kernels (no CPython wrapper to compile)."""
        return _njit(cache=True, nogil=True, error_model="numpy", no_cpython_wrapper=True,
                     no_cfunc_wrapper=True)(f)
    COMPILED = True
except ImportError:                       # numba is optional (tests/test_numba_free.py runs this path)
    def entry(f):
        return f
    jit = entry
    COMPILED = False

# Dense inverses and solves go to LAPACK through numpy.linalg in both paths: its glue costs a few
# seconds of compile once, hand-written loops cost far more per step on large blocks
# (bench/RESULTS.md, "Multibody step cost").
_inverse, _solve = np.linalg.inv, np.linalg.solve

# The packed model: I = [planar, n, nc, nb, nk, nj, nl, sizes of g, bf, mf, jf, lf, then the
# tables bi, mi, ji, li row by row], F = [g, bf, mf, jf, lf]. Inside the kernels, _model(I, F)
# gives the Model of views:
#   bi (nb, 3)  body:   coordinate offset, modes m, start of its record in bf
#   mi (nk, 4)  marker: body (-1 ground), modes m, start of its record in mf, stiffening interface (-1 none)
#   ji (nj, 7)  joint:  slides (0/1), driven (0/1), marker 1, marker 2, first row, start in jf, and its
#               orientation conditions: 3-D perpendicular pairs, planar angle row (0/1)
#               (contracts/joint_kinds.py: the kernels read the conditions, not the kind)
#   li (nl, 4)  load:   kind, marker 1, marker 2 (-1 none), start in lf
Model = namedtuple("Model", "n nc g bi bf mi mf ji jf li lf")

FORCE, TORQUE, SPRING = 0, 1, 2                             # loads
_PAIR_I = (0, 0, 1)                       # perpendicular triad pairs (a1⟂b2, a1⟂c2, b1⟂c2)
_PAIR_J = (1, 2, 2)
SLOW = 6                                  # Newton updates after which a tangent counts as poor


# ---------------------------------------------------------------- packing (Python)

def _c(a):
    return np.ascontiguousarray(a, dtype=float).ravel()


def pack_body(mass, s0, P0, I3, P1, P2, K, D, planar: bool, K_G=None):
    """A body's invariants as one float record; d = 3 (or 2 in-plane) components:
    mass, s0[d], P0[d,d], I3[d,m], P1[d·d,m], P2q[m, d·d·m] (P2q[i, kl·m + j] = P2[k,l,i,j]),
    M_qq[m,m], W (3-D: W_a = P2[b,c] − P2[c,b], a b c cyclic, as Wq[i, a·m + j];
    planar: P2[y,x] − P2[x,y]), K, D, then the number of geometric stiffening cases and their
    K̂_G[ncases, m, m] (contracts.rom.load_case_names order)."""
    d = 2 if planar else 3
    m = np.shape(K)[0]
    P2 = np.asarray(P2, float).reshape(3, 3, m, m)[:d, :d]
    Mqq = P2.trace(axis1=0, axis2=1) if m else np.zeros((0, 0))
    if planar:
        W = P2[1, 0] - P2[0, 1]
    else:
        W = np.array([P2[b, c] - P2[c, b] for b, c in ((1, 2), (2, 0), (0, 1))]).reshape(3, m, m)
        W = W.transpose(1, 0, 2)
    P2q = P2.reshape(d * d, m, m).transpose(1, 0, 2)
    parts = [[mass], np.asarray(s0, float)[:d], np.asarray(P0, float)[:d, :d],
             np.asarray(I3, float).reshape(3, m)[:d], np.asarray(P1, float).reshape(3, 3, m)[:d, :d],
             P2q, Mqq, W, K, D]
    K_G = np.zeros((0, m, m)) if K_G is None or np.size(K_G) == 0 else np.asarray(K_G, float).reshape(-1, m, m)
    return np.concatenate([_c(p) for p in parts] + [[float(len(K_G))], _c(K_G)])


def pack_marker(x, Phi_t, Phi_r):
    """x̄[d], Φ_t[d,m], Φ_r (3-D: [3,m]; planar: the in-plane rotation row [m])."""
    return np.concatenate([_c(x), _c(Phi_t), _c(Phi_r)])


def pack(planar, n, nc, g, bi, bf, mi, mf, ji, jf, li, lf):
    """The tables as one int array I and one float array F: two arrays cross into compiled
    code in well under a microsecond, a namedtuple of twelve costs ~50 µs."""
    tables = [np.asarray(t, np.int64).reshape(-1, w) for t, w in ((bi, 3), (mi, 4), (ji, 7), (li, 4))]
    floats = [np.asarray(a, float).ravel() for a in (g, bf, mf, jf, lf)]
    head = [int(planar), n, nc] + [len(t) for t in tables] + [len(a) for a in floats]
    I = np.concatenate([np.array(head, np.int64)] + [t.ravel() for t in tables])
    return I, np.concatenate(floats)


@jit
def _model(I, F):
    nb, nk, nj, nl = I[3], I[4], I[5], I[6]
    o = 12
    bi = I[o:o + 3 * nb].reshape(nb, 3)
    o += 3 * nb
    mi = I[o:o + 4 * nk].reshape(nk, 4)
    o += 4 * nk
    ji = I[o:o + 7 * nj].reshape(nj, 7)
    o += 7 * nj
    li = I[o:o + 4 * nl].reshape(nl, 4)
    e0 = I[7]
    e1 = e0 + I[8]
    e2 = e1 + I[9]
    e3 = e2 + I[10]
    return Model(I[1], I[2], F[:e0], bi, F[e0:e1], mi, F[e1:e2], ji, F[e2:e3], li, F[e3:e3 + I[11]])


# ---------------------------------------------------------------- small dense algebra

if COMPILED:
    @jit
    def mv(A, x):
        """A x."""
        out = np.empty(A.shape[0])
        for i in range(A.shape[0]):
            s = 0.0
            for j in range(A.shape[1]):
                s += A[i, j] * x[j]
            out[i] = s
        return out

    @jit
    def vm(x, A):
        """xᵀ A (= Aᵀ x)."""
        out = np.zeros(A.shape[1])
        for i in range(A.shape[0]):
            xi = x[i]
            for j in range(A.shape[1]):
                out[j] += xi * A[i, j]
        return out

    @jit
    def mm(A, B):
        """A B."""
        out = np.zeros((A.shape[0], B.shape[1]))
        for i in range(A.shape[0]):
            for k in range(A.shape[1]):
                a = A[i, k]
                for j in range(B.shape[1]):
                    out[i, j] += a * B[k, j]
        return out

    @jit
    def dot(a, b):
        s = 0.0
        for i in range(a.size):
            s += a[i] * b[i]
        return s

    @jit
    def put(M, r, c, B, s):
        """M[r:, c:] (block of B's shape) = s B."""
        for i in range(B.shape[0]):
            for j in range(B.shape[1]):
                M[r + i, c + j] = s * B[i, j]

    @jit
    def put_t(M, r, c, B):
        """M[r:, c:] (block of Bᵀ's shape) = Bᵀ."""
        for i in range(B.shape[0]):
            for j in range(B.shape[1]):
                M[r + j, c + i] = B[i, j]

    @jit
    def axpy(s, x, y):
        """y += s x."""
        for i in range(x.size):
            y[i] += s * x[i]
else:                                     # numpy for the modal-size products
    mv = vm = mm = dot = np.dot

    def put(M, r, c, B, s):
        M[r:r + B.shape[0], c:c + B.shape[1]] = s * B

    def put_t(M, r, c, B):
        M[r:r + B.shape[1], c:c + B.shape[0]] = B.T

    def axpy(s, x, y):
        y += s * x


@jit
def _amax(v):
    """max |v_i| (0 for an empty v)."""
    s = 0.0
    for i in range(v.size):
        a = abs(v[i])
        if a > s or a != a:               # NaN propagates
            s = a
    return s


# ---------------------------------------------------------------- rotations (rotations.py)

@entry
def cross(a, b):
    """a × b for 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@entry
def rotation_matrix(p):
    """A(p) = (e0² − eᵀe) I + 2 e eᵀ + 2 e0 [e]×."""
    e0, e1, e2, e3 = p[0], p[1], p[2], p[3]
    c = e0 * e0 - e1 * e1 - e2 * e2 - e3 * e3
    A = np.empty((3, 3))
    A[0, 0], A[0, 1], A[0, 2] = c + 2 * e1 * e1, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)
    A[1, 0], A[1, 1], A[1, 2] = 2 * (e2 * e1 + e0 * e3), c + 2 * e2 * e2, 2 * (e2 * e3 - e0 * e1)
    A[2, 0], A[2, 1], A[2, 2] = 2 * (e3 * e1 - e0 * e2), 2 * (e3 * e2 + e0 * e1), c + 2 * e3 * e3
    return A


@entry
def G_bar(p):
    """Ḡ = [−e, −[e]× + e0 I] (3 x 4)."""
    e0, e1, e2, e3 = p[0], p[1], p[2], p[3]
    G = np.empty((3, 4))
    G[0, 0], G[0, 1], G[0, 2], G[0, 3] = -e1, e0, e3, -e2
    G[1, 0], G[1, 1], G[1, 2], G[1, 3] = -e2, -e3, e0, e1
    G[2, 0], G[2, 1], G[2, 2], G[2, 3] = -e3, e2, -e1, e0
    return G


@jit
def _a_skew(A, v):
    """A [v]× (3 x 3); column j is A (v × e_j)."""
    out = np.empty((3, 3))
    for i in range(3):
        out[i, 0] = A[i, 1] * v[2] - A[i, 2] * v[1]
        out[i, 1] = A[i, 2] * v[0] - A[i, 0] * v[2]
        out[i, 2] = A[i, 0] * v[1] - A[i, 1] * v[0]
    return out


@jit
def _d_rotate_into(J, p, A, G, x):
    """J[:, 3:7] = ∂(A(p) x)/∂p, exact for the quadratic A(p): −2A[x]×Ḡ along the sphere,
    2Ax along p (pᵀ/|p|²)."""
    s = 2.0 / (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3])
    for i in range(3):
        a0 = A[i, 1] * x[2] - A[i, 2] * x[1]                 # row i of A[x]×
        a1 = A[i, 2] * x[0] - A[i, 0] * x[2]
        a2 = A[i, 0] * x[1] - A[i, 1] * x[0]
        ax = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
        for j in range(4):
            J[i, 3 + j] = -2.0 * (a0 * G[0, j] + a1 * G[1, j] + a2 * G[2, j]) + s * ax * p[j]


@jit
def _mm_into(J, c, A, B, s):
    """J[:, c:c + B.shape[1]] = s A B (A 3 x 3)."""
    for i in range(3):
        for j in range(B.shape[1]):
            J[i, c + j] = s * (A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j])


@entry
def rot2(theta):
    c, s = np.cos(theta), np.sin(theta)
    A = np.empty((2, 2))
    A[0, 0], A[0, 1], A[1, 0], A[1, 1] = c, -s, s, c
    return A


@jit
def _perp(v):
    """J v with J = [[0, −1], [1, 0]]."""
    out = np.empty(2)
    out[0], out[1] = -v[1], v[0]
    return out


@jit
def _mv3(A, v):
    """A v (A 3 x 3) as a tuple: 3-vectors stay in registers instead of the heap."""
    return (A[0, 0] * v[0] + A[0, 1] * v[1] + A[0, 2] * v[2],
            A[1, 0] * v[0] + A[1, 1] * v[1] + A[1, 2] * v[2],
            A[2, 0] * v[0] + A[2, 1] * v[1] + A[2, 2] * v[2])


@jit
def _tmv3(A, v):
    """Aᵀ v (A 3 x 3) as a tuple."""
    return (A[0, 0] * v[0] + A[1, 0] * v[1] + A[2, 0] * v[2],
            A[0, 1] * v[0] + A[1, 1] * v[1] + A[2, 1] * v[2],
            A[0, 2] * v[0] + A[1, 2] * v[1] + A[2, 2] * v[2])


@jit
def _cross3(a, b):
    """a × b as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def _mat3v(A, v):
    """A v for a 3 x m A, as a tuple."""
    s0, s1, s2 = 0.0, 0.0, 0.0
    for j in range(v.size):
        s0 += A[0, j] * v[j]
        s1 += A[1, j] * v[j]
        s2 += A[2, j] * v[j]
    return (s0, s1, s2)


@jit
def _mv4(G, v):
    """G v for a 3 x 4 G, as a tuple."""
    return (G[0, 0] * v[0] + G[0, 1] * v[1] + G[0, 2] * v[2] + G[0, 3] * v[3],
            G[1, 0] * v[0] + G[1, 1] * v[1] + G[1, 2] * v[2] + G[1, 3] * v[3],
            G[2, 0] * v[0] + G[2, 1] * v[1] + G[2, 2] * v[2] + G[2, 3] * v[3])


@jit
def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# ---------------------------------------------------------------- records

@jit
def _body_record(bf, o, m, d, nw):
    """mass, s0, P0, I3, P1, P2q, M_qq, W, K, D of the record at o (d components; W: nw·m columns)."""
    mass = bf[o]
    o += 1
    s0 = bf[o:o + d]
    P0 = bf[o + d:o + d + d * d].reshape(d, d)
    o += d + d * d
    I3 = bf[o:o + d * m].reshape(d, m)
    o += d * m
    P1 = bf[o:o + d * d * m].reshape(d * d, m)
    o += d * d * m
    P2q = bf[o:o + d * d * m * m].reshape(m, d * d * m)
    o += d * d * m * m
    Mqq = bf[o:o + m * m].reshape(m, m)
    o += m * m
    W = bf[o:o + nw * m * m].reshape(m, nw * m)
    o += nw * m * m
    K = bf[o:o + m * m].reshape(m, m)
    D = bf[o + m * m:o + 2 * m * m].reshape(m, m)
    return mass, s0, P0, I3, P1, P2q, Mqq, W, K, D


@jit
def _body_stiffening(bf, o, m, d, nw):
    """The geometric stiffening cases of the record at o: K̂_G (ncases, m, m), after D."""
    o += 1 + d + d * d + d * m + d * d * m + d * d * m * m + m * m + nw * m * m + 2 * m * m
    nc = int(bf[o])
    return bf[o + 1:o + 1 + nc * m * m].reshape(nc, m, m)


@jit
def _marker_record(mf, o, m, d, nr):
    """x̄ (d), Φ_t (d, m), Φ_r (nr, m)."""
    return (mf[o:o + d], mf[o + d:o + d + d * m].reshape(d, m),
            mf[o + d + d * m:o + d + d * m + nr * m].reshape(nr, m))


# ---------------------------------------------------------------- 3-D body terms (flexible_body.py)

@jit
def _body3_moments(P0, I3, P1, P2q, s0, q):
    """S = s0 + I3 q (tuple), B_kl = P1[k,l] + qᵀP2[k,l] (9 x m, row 3k + l) and J = tr(P) I − P
    with P_kl = P0 + B_kl·q + P1[l,k]·q = ∫ρ u_k u_l (symmetrised)."""
    m = q.size
    Iq = _mat3v(I3, q)
    S = (s0[0] + Iq[0], s0[1] + Iq[1], s0[2] + Iq[2])
    B = vm(q, P2q).reshape(9, m)
    for kl in range(9):
        for j in range(m):
            B[kl, j] += P1[kl, j]
    P = P0.copy()
    for k in range(3):
        for l in range(3):
            for j in range(m):
                P[k, l] += (B[3 * k + l, j] + P1[3 * l + k, j]) * q[j]
    tr = P[0, 0] + P[1, 1] + P[2, 2]
    J = np.empty((3, 3))
    for k in range(3):
        for l in range(3):
            J[k, l] = (tr if k == l else 0.0) - 0.5 * (P[k, l] + P[l, k])
    return S, B, J


@jit
def body3_terms(bf, o, m, A, q, w, qd, g):
    """The body's mass matrix in blocks M = [[m I, M_Rω, M_Rq], [·, J, m_ωf], [·, ·, M_qq]] and
    f = Q_g − Q_v − [0, 0, K q + D q̇] in v = [Ṙ, ω̄, q̇]."""
    mass, s0, P0, I3, P1, P2q, Mqq, Wq, K, D = _body_record(bf, o, m, 3, 3)
    S, B, J = _body3_moments(P0, I3, P1, P2q, s0, q)
    mwf = np.empty((3, m))                                  # m_ωf[a] = ε_abc B_bc
    for j in range(m):
        mwf[0, j] = B[5, j] - B[7, j]
        mwf[1, j] = B[6, j] - B[2, j]
        mwf[2, j] = B[1, j] - B[3, j]
    MRw = _a_skew(A, S)                                     # M_Rω = −A[S]×
    for k in range(3):
        for l in range(3):
            MRw[k, l] = -MRw[k, l]
    MRq = mm(A, I3)
    # Q_v,R = A(ω×(ω×S) + 2 ω×(I3 q̇))
    a, b = _cross3(w, _cross3(w, S)), _cross3(w, _mat3v(I3, qd))
    QvR = _mv3(A, (a[0] + 2.0 * b[0], a[1] + 2.0 * b[1], a[2] + 2.0 * b[2]))
    # Q_v,ω = ω×(Jω) + 2(ω tr(Q_uw) − Q_uwᵀ ω), Q_uw[k,l] = B_kl·q̇
    Quw = mv(B, qd)
    trQ = Quw[0] + Quw[4] + Quw[8]
    wJw = _cross3(w, _mv3(J, w))
    gb = _tmv3(A, g)                                        # gravity: [m g, S × Aᵀg, I3ᵀ Aᵀg]
    Sg = _cross3(S, gb)
    f = np.empty(6 + m)
    for l in range(3):
        Qvw = wJw[l] + 2.0 * (w[l] * trQ - (Quw[l] * w[0] + Quw[3 + l] * w[1] + Quw[6 + l] * w[2]))
        f[l] = mass * g[l] - QvR[l]
        f[3 + l] = Sg[l] - Qvw
    # Q_v,q = Σ_kl ω_k ω_l B_kl − |ω|² Σ_k B_kk + 2 Σ_a ω_a q̇ᵀ W_a
    Wqd = vm(qd, Wq)
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for j in range(m):
        Qvq = -w2 * (B[0, j] + B[4, j] + B[8, j]) + 2.0 * (w[0] * Wqd[j] + w[1] * Wqd[m + j] + w[2] * Wqd[2 * m + j])
        for k in range(3):
            Qvq += w[k] * (w[0] * B[3 * k, j] + w[1] * B[3 * k + 1, j] + w[2] * B[3 * k + 2, j])
        el = 0.0                                            # K q + D q̇
        for i in range(m):
            el += K[j, i] * q[i] + D[j, i] * qd[i]
        f[6 + j] = gb[0] * I3[0, j] + gb[1] * I3[1, j] + gb[2] * I3[2, j] - Qvq - el
    return mass, MRw, MRq, J, mwf, Mqq, f


@jit
def body3_velocity_tangent(bf, o, m, A, q, w, qd):
    """∂Q_v/∂v (v = [Ṙ, ω̄, q̇]; zero in Ṙ) in blocks [[C_Rω, C_Rq], [C_ωω, C_ωq], [C_qω, C_qq]]:
      C_Rω = A(ω Sᵀ + (ω·S) I − 2 S ωᵀ − 2[I3 q̇]×),   C_Rq = 2 A [ω]× I3
      C_ωω = [ω]× J − [Jω]× + 2(tr(Q_uw) I − Q_uwᵀ),   C_ωq[:, j] = 2(ω Σ_k B_kk[j] − Σ_k ω_k B_k·[j])
      C_qω[j, a] = Σ_l ω_l (B_al + B_la)[j] − 2ω_a Σ_k B_kk[j] + 2 (q̇ᵀ W_a)[j],   C_qq = 2 Σ_a ω_a W_aᵀ."""
    mass, s0, P0, I3, P1, P2q, Mqq, Wq, K, D = _body_record(bf, o, m, 3, 3)
    S, B, J = _body3_moments(P0, I3, P1, P2q, s0, q)
    u = _mat3v(I3, qd)
    wS = _dot3(w, S)
    T = np.empty((3, 3))
    for k in range(3):
        for l in range(3):
            T[k, l] = w[k] * S[l] - 2.0 * S[k] * w[l] + (wS if k == l else 0.0)
    T[0, 1] += 2.0 * u[2]                                   # − 2[u]×
    T[0, 2] -= 2.0 * u[1]
    T[1, 2] += 2.0 * u[0]
    T[1, 0] -= 2.0 * u[2]
    T[2, 0] += 2.0 * u[1]
    T[2, 1] -= 2.0 * u[0]
    CRw = mm(A, T)
    wI = np.empty((3, m))                                   # [ω]× I3
    for j in range(m):
        c = _cross3(w, (I3[0, j], I3[1, j], I3[2, j]))
        wI[0, j], wI[1, j], wI[2, j] = 2.0 * c[0], 2.0 * c[1], 2.0 * c[2]
    CRq = mm(A, wI)
    Quw = mv(B, qd)
    trQ = Quw[0] + Quw[4] + Quw[8]
    Jw = _mv3(J, w)
    Cww = np.empty((3, 3))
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
    Cwq, Cqw, Cqq = np.empty((3, m)), np.empty((m, 3)), np.empty((m, m))
    Wqd = vm(qd, Wq)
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
def _frames3(model, x):
    """A(p) (nb, 3, 3) and Ḡ(p) (nb, 3, 4) of every body, once per evaluation."""
    nb = model.bi.shape[0]
    As, Gs = np.empty((nb, 3, 3)), np.empty((nb, 3, 4))
    for b in range(nb):
        c = model.bi[b, 0]
        As[b] = rotation_matrix(x[c + 3:c + 7])
        Gs[b] = G_bar(x[c + 3:c + 7])
    return As, Gs


@jit
def _bodies3(model, As, Gs, x, xd, M, f):
    """Lᵀ M L and Lᵀ f per body, L = diag(I, 2Ḡ, I) (ω̄ = 2Ḡṗ), into the system's M and f."""
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        A, G = As[b], Gs[b]
        e = c + 7 + m
        pd = xd[c + 3:c + 7]
        w = (2.0 * (G[0, 0] * pd[0] + G[0, 1] * pd[1] + G[0, 2] * pd[2] + G[0, 3] * pd[3]),
             2.0 * (G[1, 0] * pd[0] + G[1, 1] * pd[1] + G[1, 2] * pd[2] + G[1, 3] * pd[3]),
             2.0 * (G[2, 0] * pd[0] + G[2, 1] * pd[1] + G[2, 2] * pd[2] + G[2, 3] * pd[3]))
        mass, MRw, MRq, J, mwf, Mqq, fv = body3_terms(model.bf, model.bi[b, 2], m, A, x[c + 7:e], w, xd[c + 7:e],
                                                      model.g)
        JG = mm(J, G)
        for i in range(3):
            M[c + i, c + i] = mass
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


# ---------------------------------------------------------------- 3-D markers (markers.py)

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
    """Zeros for ∂(·)/∂(its body's coordinates) of marker k (nr rigid ones), or rows x 0 if not wanted."""
    return np.zeros((rows, nr + model.mi[k, 1] if want else 0))


@jit
def _marker3_point(model, As, Gs, k, x, Jr):
    """Body, its coordinate offset and r; ∂r/∂(R, p, q) = [I, ∂(A u)/∂p, A Φ_t] into Jr
    (zeros of _jac; skipped if it has no columns)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
    if b < 0:
        return b, 0, xl.copy()
    c = model.bi[b, 0]
    A = As[b]
    u = _local3(xl, Phi_t, x[c + 7:c + 7 + m])
    if Jr.shape[1] > 0:
        for i in range(3):
            Jr[i, i] = 1.0
        _d_rotate_into(Jr, x[c + 3:c + 7], A, Gs[b], u)
        _mm_into(Jr, 7, A, Phi_t, 1.0)
    Au = _mv3(A, u)
    r = np.empty(3)
    for i in range(3):
        r[i] = x[c + i] + Au[i]
    return b, c, r


@jit
def _marker3_triad(model, As, Gs, k, x, T, Jd, use):
    """Directions d_k = A (t_k + θ × t_k), θ = Φ_r q, of the body-frame triad rows t_k (ground:
    the world triad T); ∂d_k/∂(R, p, q) = [0, ∂(A d̃_k)/∂p, −A [t_k]× Φ_r] into Jd[k] (3 x 3 x w,
    skipped if w = 0). Only the rows k with bit k of `use` set."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    d = T.copy()
    if b < 0:
        return d
    xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
    c = model.bi[b, 0]
    A, G, p = As[b], Gs[b], x[c + 3:c + 7]
    th = _mat3v(Phi_r, x[c + 7:c + 7 + m])
    for i in range(3):
        if not (use >> i) & 1:
            continue
        t = T[i]
        tt = _cross3(th, t)
        dt = (t[0] + tt[0], t[1] + tt[1], t[2] + tt[2])
        Adt = _mv3(A, dt)
        for l in range(3):
            d[i, l] = Adt[l]
        if Jd.shape[2] == 0:
            continue
        _d_rotate_into(Jd[i], p, A, G, dt)
        for l in range(3):                       # −A [t]× Φ_r, row l of A[t]× as scalars
            a0 = A[l, 1] * t[2] - A[l, 2] * t[1]
            a1 = A[l, 2] * t[0] - A[l, 0] * t[2]
            a2 = A[l, 0] * t[1] - A[l, 1] * t[0]
            for j in range(m):
                Jd[i, l, 7 + j] = -(a0 * Phi_r[0, j] + a1 * Phi_r[1, j] + a2 * Phi_r[2, j])
    return d


@jit
def _marker3_rotation_jacobian(model, As, Gs, k, x):
    """∂π/∂(R, p, q) of the virtual rotation δπ = A (2Ḡ δp + Φ_r δq) (world)."""
    b, m = model.mi[k, 0], model.mi[k, 1]
    xl, Phi_t, Phi_r = _marker_record(model.mf, model.mi[k, 2], m, 3, 3)
    Jp = np.zeros((3, 7 + m))
    _mm_into(Jp, 3, As[b], Gs[b], 2.0)
    _mm_into(Jp, 7, As[b], Phi_r, 1.0)
    return Jp


# ---------------------------------------------------------------- 3-D joints (joints.py)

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
def _joints3(model, As, Gs, x, drive, phi, Jc):
    """Coincidence r1 − r2, perpendicularity d1_i · d2_j, drive (c1·b2) cos θ_d − (b1·b2) sin θ_d;
    then |p|² − 1 of every body. The Jacobian rows go into Jc unless it is empty."""
    with_jac = Jc.shape[0] > 0
    ji = model.ji
    for j in range(ji.shape[0]):
        slides, driven, k1, k2, row, o, npairs = ji[j, 0], ji[j, 1], ji[j, 2], ji[j, 3], ji[j, 4], ji[j, 5], ji[j, 6]
        T1 = model.jf[o:o + 9].reshape(3, 3)
        T2 = model.jf[o + 9:o + 18].reshape(3, 3)
        Jr1, Jr2 = _jac(model, k1, 3, 7, with_jac), _jac(model, k2, 3, 7, with_jac)
        Jd1, Jd2 = _jac(model, k1, 9, 7, with_jac), _jac(model, k2, 9, 7, with_jac)
        Jd1, Jd2 = Jd1.reshape(3, 3, Jd1.shape[1]), Jd2.reshape(3, 3, Jd2.shape[1])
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


# ---------------------------------------------------------------- loads (forces.py)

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
                Jp = _marker3_rotation_jacobian(model, As, Gs, k1, x)
                c = model.bi[model.mi[k1, 0], 0]
                axpy(1.0, vm(model.lf[o:o + 3], Jp), f[c:c + Jp.shape[1]])
        elif loads.ndim == 3:
            J1, J2 = _jac(model, k1, 3, 7, True), _jac(model, k2, 3, 7, True)
            b1, c1, r1 = _marker3_point(model, As, Gs, k1, x, J1)
            b2, c2, r2 = _marker3_point(model, As, Gs, k2, x, J2)
            _spring(model.lf[o:o + 3], xd, f, b1, c1, r1, J1, b2, c2, r2, J2)


@jit
def _body_potential(g, mass, s0, I3, K, R, A, q):
    """Gravity −g·(m R + A S), S = s0 + I3 q, and elastic ½ qᵀ K q."""
    S = mv(I3, q)
    for k in range(S.size):
        S[k] += s0[k]
    return -(mass * dot(g, R) + dot(g, mv(A, S))), 0.5 * dot(q, mv(K, q))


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
        mass, s0, P0, I3, P1, P2q, Mqq, W, K, D = _body_record(model.bf, model.bi[b, 2], m, d, nw)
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
def _marker_point(tag, model, As, Gs, k, x, Jr):
    """r of marker k, 3-D or planar."""
    if tag.ndim == 2:
        return _marker2_point(model, k, x, Jr)[2]
    return _marker3_point(model, As, Gs, k, x, Jr)[2]


# ---------------------------------------------------------------- planar (planar.py)

@jit
def _body2_moments(I3, P1, P2q, s0, q):
    """S = s0 + I3 q and B_kl = P1[k,l] + qᵀP2[k,l] (rows xx, xy, yx, yy)."""
    S = mv(I3, q)
    S[0] += s0[0]
    S[1] += s0[1]
    B = vm(q, P2q).reshape(4, q.size)
    for kl in range(4):
        for j in range(q.size):
            B[kl, j] += P1[kl, j]
    return S, B


@jit
def body2_terms(bf, o, m, A, q, thd, qd, g):
    """M(q) (3+m) and f = gravity − Q_v − (K q + D q̇) in (R, θ, q)."""
    mass, s0, P0, I3, P1, P2q, Mqq, W, K, D = _body_record(bf, o, m, 2, 1)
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
    f[0] = mass * g[0] - QvR[0]
    f[1] = mass * g[1] - QvR[1]
    f[2] = dot(AJS, g) - 2 * thd * dot(trB, qd)
    I3g, Wqd, Kq, Dqd = vm(vm(g, A), I3), mv(W, qd), mv(K, q), mv(D, qd)
    for j in range(m):
        f[3 + j] = I3g[j] + thd * thd * trB[j] - 2 * thd * Wqd[j] - Kq[j] - Dqd[j]
    return M, f


@jit
def body2_velocity_tangent(bf, o, m, A, q, thd, qd):
    """∂Q_v/∂(Ṙ, θ̇, q̇) (3+m square, zero in Ṙ): ∂Q_v,R = [A(−2θ̇ S + 2 J I3 q̇), 2θ̇ A J I3],
    ∂Q_v,θ = [2 (B_xx + B_yy)·q̇, 2θ̇ (B_xx + B_yy)], ∂Q_v,q = [−2θ̇ (B_xx + B_yy) + 2 W q̇, 2θ̇ W]."""
    mass, s0, P0, I3, P1, P2q, Mqq, W, K, D = _body_record(bf, o, m, 2, 1)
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
def _bodies2(model, x, xd, M, f):
    for b in range(model.bi.shape[0]):
        c, m = model.bi[b, 0], model.bi[b, 1]
        e = c + 3 + m
        Mb, fb = body2_terms(model.bf, model.bi[b, 2], m, rot2(x[c + 2]), x[c + 3:e], xd[c + 2], xd[c + 3:e],
                             model.g)
        put(M, c, c, Mb, 1.0)
        for i in range(3 + m):
            f[c + i] = fb[i]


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
def _joint_rows(tag, model, j):
    """First row and row count of joint j (the |p|² − 1 rows follow the joints in 3-D)."""
    ji = model.ji
    end = ji[j + 1, 4] if j + 1 < ji.shape[0] else model.nc - (0 if tag.ndim == 2 else model.bi.shape[0])
    return ji[j, 4], end - ji[j, 4]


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
    return _body_stiffening(model.bf, model.bi[b, 2], model.bi[b, 1], d, nw)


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
    """f_q −= (Σ_c λ_c K̂_G,c) q of every body with load cases."""
    nr = 3 if tag.ndim == 2 else 7
    for b in range(model.bi.shape[0]):
        KG = _cases(tag, model, b)
        if KG.shape[0]:
            S = _stiffening_sum(tag, model, b, KG, x, xd, xdd, lam, Jc)
            c = model.bi[b, 0] + nr
            Sq = mv(S, x[c:c + S.shape[0]])
            for i in range(S.shape[0]):
                f[c + i] -= Sq[i]


# ---------------------------------------------------------------- the system (system.py, planar.py)
# The entry points take switches, each an empty array whose number of dimensions selects code:
# numba specialises on the argument types and prunes a branch `sw.ndim == k` at compile time,
# so a scene compiles only the code it uses (one cache entry per combination):
#   tag    SPATIAL (1-D) or PLANAR (2-D): 3-D or planar bodies, markers and joints
#   loads  OFF (1-D), ON (2-D): forces and torques, WITH_SPRINGS (3-D): and spring–dampers
#   proj   OFF or ON: velocity projection after each step (run, STEPS)
SPATIAL, PLANAR = np.empty(0), np.empty((0, 0))
OFF, ON, WITH_SPRINGS = np.empty(0), np.empty((0, 0)), np.empty((0, 0, 0))


def switches(planar: bool, load_kinds, project: bool = False) -> tuple:
    """(tag, loads, proj) of a system: its frame, the kinds of its loads (FORCE, TORQUE, SPRING
    codes) and whether the integrator projects velocities. Every call of `run` for one system
    passes the same switches, so that one compiled version serves them all. Geometric
    stiffening is no switch: a body without load cases skips it at run time, so that a scene
    and its stiffened variant (the model-form estimate) share one compile."""
    kinds = set(load_kinds)
    loads = WITH_SPRINGS if SPRING in kinds else ON if kinds else OFF
    return PLANAR if planar else SPATIAL, loads, ON if project else OFF


@jit
def _evaluate(tag, loads, model, x, xd, xdd, lam, drive, M, f, phi, Jc, E):
    """M(x), f(x, ẋ) of M ẍ + Φ_xᵀ λ = f, Φ(x, t) and (unless Jc is empty) Φ_x, into the
    buffers; returns r = M ẍ − f + Φ_xᵀ λ. With a 3-vector E also the energies: kinetic
    ½ ẋᵀ M ẋ, potential (gravity and loads), elastic."""
    M[:] = 0.0
    if Jc.shape[0] > 0:
        Jc[:] = 0.0
    if tag.ndim == 2:
        _bodies2(model, x, xd, M, f)
        if loads.ndim >= 2:
            _loads2(loads, model, x, xd, f)
        _joints2(model, x, drive, phi, Jc)
    else:
        As, Gs = _frames3(model, x)
        _bodies3(model, As, Gs, x, xd, M, f)
        if loads.ndim >= 2:
            _loads3(loads, model, As, Gs, x, xd, f)
        _joints3(model, As, Gs, x, drive, phi, Jc)
    _stiffening(tag, model, x, xd, xdd, lam, Jc, f)
    r = mv(M, xdd)
    for i in range(r.size):
        r[i] -= f[i]
    for k in range(Jc.shape[0]):
        for i in range(Jc.shape[1]):
            r[i] += lam[k] * Jc[k, i]
    if E.size == 3:
        E[0] = 0.5 * dot(xd, mv(M, xd))
        if tag.ndim == 2:
            E[1], E[2] = _potential(tag, loads, model, np.empty((0, 3, 3)), np.empty((0, 3, 4)), x)
        else:
            E[1], E[2] = _potential(tag, loads, model, As, Gs, x)
    return r


@entry
def frame_history(tag, I, F, X, b):
    """R (N, 3) and A (N, 3, 3) of body b's frame (planar: in the plane z = 0)."""
    c = I[12 + 3 * b]
    N = X.shape[0]
    R = np.zeros((N, 3))
    A = np.zeros((N, 3, 3))
    for k in range(N):
        if tag.ndim == 2:
            R[k, 0], R[k, 1] = X[k, c], X[k, c + 1]
            put(A[k], 0, 0, rot2(X[k, c + 2]), 1.0)
            A[k, 2, 2] = 1.0
        else:
            for i in range(3):
                R[k, i] = X[k, c + i]
            put(A[k], 0, 0, rotation_matrix(X[k, c + 3:c + 7]), 1.0)
    return R, A


@entry
def marker_history(tag, I, F, X, b, xl, Phi_t):
    """World positions (N, 3) of the point x̄ + Φ_t q of body b (b < 0: the fixed point xl)."""
    N = X.shape[0]
    d = xl.size
    out = np.zeros((N, 3))
    for k in range(N):
        if b < 0:
            r = xl
        else:
            c, m = I[12 + 3 * b], I[13 + 3 * b]
            if tag.ndim == 2:
                r = marker_position(xl, Phi_t, X[k, c:c + 2], rot2(X[k, c + 2]), X[k, c + 3:c + 3 + m])
            else:
                r = marker_position(xl, Phi_t, X[k, c:c + 3], rotation_matrix(X[k, c + 3:c + 7]),
                                    X[k, c + 7:c + 7 + m])
        for i in range(d):
            out[k, i] = r[i]
    return out


# ---------------------------------------------------------------- generalised-α (generalized_alpha.py)

@jit
def _velocity_tangent(tag, model, b, x, xd, H, s):
    """H += s ∂(−f)/∂ẋ of body b's quadratic velocity terms, in its own coordinates:
    Lᵀ (∂Q_v/∂v) L with L = diag(I, 2Ḡ, I) (planar: L = I)."""
    c, m = model.bi[b, 0], model.bi[b, 1]
    if tag.ndim == 2:
        e = c + 3 + m
        C = body2_velocity_tangent(model.bf, model.bi[b, 2], m, rot2(x[c + 2]), x[c + 3:e], xd[c + 2], xd[c + 3:e])
        for i in range(3 + m):
            for j in range(3 + m):
                H[i, j] += s * C[i, j]
        return
    e = c + 7 + m
    A, G = rotation_matrix(x[c + 3:c + 7]), G_bar(x[c + 3:c + 7])
    w = _mv4(G, xd[c + 3:c + 7])
    w = (2.0 * w[0], 2.0 * w[1], 2.0 * w[2])
    CRw, CRq, Cww, Cwq, Cqw, Cqq = body3_velocity_tangent(model.bf, model.bi[b, 2], m, A, x[c + 7:e], w, xd[c + 7:e])
    CRp, CwG, CqG = mm(CRw, G), mm(Cww, G), mm(Cqw, G)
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


@jit
def _block_tangent(tag, model, x, xd, xdd, lam, M, KC, Jc, s, ibp, Hinv, wts, Y, Sc):
    """The analytic iteration matrix [[H, Φ_xᵀ], [Φ_x, 0]], H = M + KC + s ∂(−f)/∂ẋ, is block-
    diagonal in H: factorised by bodies. H_b' = H_b + w_b n_bᵀ n_b (3-D: n_b the Φ_x row of the
    body's |p|² − 1, which closes H_b's null direction along p; an augmented Lagrangian, it leaves
    the solution unchanged), Hinv = H_b'⁻¹ (rows of body b), Y = H'⁻¹ Φ_xᵀ, Sc = (Φ_x Y)⁻¹."""
    nb, nc = model.bi.shape[0], Jc.shape[0]
    nr = 3 if tag.ndim == 2 else 7
    Sig = np.zeros((nc, nc))
    for b in range(nb):
        c, m = model.bi[b, 0], model.bi[b, 1]
        w = nr + m
        H = np.empty((w, w))
        for i in range(w):
            for j in range(w):
                H[i, j] = M[c + i, c + j] + KC[c + i, c + j]
        _velocity_tangent(tag, model, b, x, xd, H, s)
        KG = _cases(tag, model, b)
        if KG.shape[0]:                          # λ_c lagged: K_t gets Σ λ_c K̂_G,c
            KGs = _stiffening_sum(tag, model, b, KG, x, xd, xdd, lam, Jc)
            for i in range(m):
                for j in range(m):
                    H[nr + i, nr + j] += KGs[i, j] * ibp
        if tag.ndim != 2:
            rn = nc - nb + b
            wts[b] = 0.25 * (H[3, 3] + H[4, 4] + H[5, 5] + H[6, 6]) / dot(Jc[rn, c + 3:c + 7], Jc[rn, c + 3:c + 7])
            for i in range(4):
                for j in range(4):
                    H[3 + i, 3 + j] += wts[b] * Jc[rn, c + 3 + i] * Jc[rn, c + 3 + j]
        Hi = _inverse(H)
        put(Hinv, c, 0, Hi, 1.0)
        rows = np.empty(nc, np.int64)            # the constraint rows on this body
        nr_b = 0
        for k in range(nc):
            for j in range(w):
                if Jc[k, c + j] != 0.0:
                    rows[nr_b] = k
                    nr_b += 1
                    break
        for i in range(w):                       # Y = H'⁻¹ Φ_xᵀ (zero off the body's rows)
            for k in range(nc):
                Y[c + i, k] = 0.0
            for kk in range(nr_b):
                k = rows[kk]
                acc = 0.0
                for j in range(w):
                    acc += Hi[i, j] * Jc[k, c + j]
                Y[c + i, k] = acc
        for ii in range(nr_b):                   # Φ_x Y, body by body
            for kk in range(nr_b):
                acc = 0.0
                for j in range(w):
                    acc += Jc[rows[ii], c + j] * Y[c + j, rows[kk]]
                Sig[rows[ii], rows[kk]] += acc
    if nc:
        Sc[:] = _inverse(Sig)


@jit
def _block_solve(tag, model, Hinv, wts, Jt, Y, Sc, a, bb):
    """(dx, dλ) of [[H, Φ_xᵀ], [Φ_x, 0]] [dx; dλ] = [a; bb] from _block_tangent's factors (Φ_x = Jt):
    y = H'⁻¹ (a + Σ_b n_bᵀ w_b bb_b), dλ = Sc (Φ_x y − bb), dx = y − Y dλ."""
    nb, nc, n = model.bi.shape[0], Jt.shape[0], a.size
    nr = 3 if tag.ndim == 2 else 7
    a2 = a.copy()
    if tag.ndim != 2:
        for b in range(nb):
            c, rn = model.bi[b, 0], nc - nb + b
            for i in range(4):
                a2[c + 3 + i] += wts[b] * Jt[rn, c + 3 + i] * bb[rn]
    y = np.empty(n)
    for b in range(nb):
        c, w = model.bi[b, 0], nr + model.bi[b, 1]
        for i in range(w):
            acc = 0.0
            for j in range(w):
                acc += Hinv[c + i, j] * a2[c + j]
            y[c + i] = acc
    z = mv(Jt, y)
    for k in range(nc):
        z[k] -= bb[k]
    dl = mv(Sc, z)
    dx = mv(Y, dl)
    for i in range(n):
        dx[i] = y[i] - dx[i]
    return dx, dl


@jit
def _project_velocity(proj, tag, model, x, xd, drive, rate, M, Jc):
    """With proj ON: ẋ ← ẋ + δ, δ the mass-orthogonal correction onto Φ_x ẋ + Φ_t = 0:
    [[M, Φ_xᵀ], [Φ_x, 0]] [δ; μ] = [0; −(Φ_x ẋ + Φ_t)] (Bayo & Ledesma 1996), Φ_t by a central
    difference in the drive angles θ_d ± ε θ̇_d. M, Φ_x of the converged iterate. The switch
    is tested here, not in the caller: numba prunes on it only in the function that takes it
    as an argument, not in code inlined from elsewhere."""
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
        As, Gs = _frames3(model, x)
        _joints3(model, As, Gs, x, dp, pp, none)
        _joints3(model, As, Gs, x, dm, pm, none)
    A = np.zeros((n + nc, n + nc))
    put(A, 0, 0, M, 1.0)
    put_t(A, 0, n, Jc)
    put(A, n, 0, Jc, 1.0)
    rhs = np.zeros(n + nc)
    c = mv(Jc, xd)
    for i in range(nc):
        rhs[n + i] = -(c[i] + (pp[i] - pm[i]) / (2 * eps))
    d = _solve(A, rhs.reshape(n + nc, 1))
    for i in range(n):
        xd[i] += d[i, 0]


EVALUATE, STEPS = 0, 1


@entry
def run(tag, loads, proj, op, I, F, drives, rates, X, V, A, L, x0, xd0, xdd0, a0, lam0, par, max_iter, KC,
        Sinv, state, its, last, M, f, phi, Jc, E, res):
    """The one compiled entry of the solver (the switches: see above); `op` picks the work.
    One entry instead of one per use: numba compiles every kernel below an entry into the
    entry's own machine code, so each further entry would compile _evaluate again.

    EVALUATE: N = len(X) states (rows of X, V, A = ẍ, L = λ, drives = θ_d): _evaluate of each
    into M, f, phi and Jc (unless empty), so they hold the last row's; the energies into E[k]
    (if E has 3 columns), max |Φ| into res[k]. Returns (N, 0).

    STEPS: k = len(drives) steps t -> t + h (Arnold & Brüls) from (x0, ẋ0, ẍ0, a0, λ0): the state
    after step i into rows i of X, V, L, its residual evaluations into its[i], the last ẍ and a
    into last[0], last[1]. Returns (steps done, max |r| of the failed step or of the last one).
    With proj ON (ρ∞ > 0.99) each accepted ẋ is projected onto the velocity constraint
    (_project_velocity; θ̇_d of the drives in `rates`): at ρ∞ = 1 the index-3 step leaves the
    normal velocity alternating ±v (the trapezoidal rule on Φ = 0), which feeds a 2h mode of ẍ
    and λ that grows until Newton fails; projected, the energy error stays at the O(h²) level
    of the first period (README, "What happens at the extremes").

    Tangent policy (state[0] = 0): the analytic S = [[M + KC + (γ'/β') ∂(−f)/∂ẋ, Φ_xᵀ], [Φ_x, 0]]
    at the first iterate, KC = (γ'/β') D + K/β' of the modal blocks, factorised by bodies
    (_block_tangent); if Newton needs more than SLOW updates, the finite-difference tangent at
    the current iterate takes over (dense, inverted into Sinv) and is kept for the next steps
    (state[0] = 1, modified Newton) until it too becomes slow. A failed step is retried once
    from the predictor with a fresh finite-difference tangent."""
    model = _model(I, F)
    if op == EVALUATE:
        for k in range(X.shape[0]):
            _evaluate(tag, loads, model, X[k], V[k], A[k], L[k], drives[k], M, f, phi, Jc, E[k])
            res[k] = _amax(phi)
        return X.shape[0], 0.0
    h, am, af, gamma, beta, bp, gp, tol = par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7]
    n, nc = x0.size, lam0.size
    M, f, phi, Jc = np.empty((n, n)), np.empty(n), np.empty(nc), np.empty((nc, n))
    S = np.empty((n + nc, n + nc))
    rhs = np.empty(n + nc)
    E, none = np.empty(0), np.empty((0, 0))
    nb = model.bi.shape[0]                       # the analytic tangent's factors (_block_tangent)
    Hinv, wts, Jt, Y, Sc = np.zeros((n, n)), np.zeros(nb), np.empty((nc, n)), np.empty((n, nc)), np.empty((nc, nc))
    xn, xdn, xddn, an, lamn = x0.copy(), xd0.copy(), xdd0.copy(), a0.copy(), lam0.copy()
    a, xd_p, x_p = np.empty(n), np.empty(n), np.empty(n)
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
            x, xd, xdd, lam = x_p.copy(), xd_p.copy(), np.zeros(n), lamn.copy()
            if attempt == 0:
                for i in range(n):
                    xdd[i] = xddn[i]
                    x[i] += xddn[i] / bp
                    xd[i] += gp / bp * xddn[i]
            else:
                state[0] = 1
            have = attempt == 0 and state[0] == 1    # a kept finite-difference tangent
            k0 = 0                                   # the iteration its tangent was formed at
            small = False
            for it in range(max_iter + 1):
                r = _evaluate(tag, loads, model, x, xd, xdd, lam, drive, M, f, phi, Jc, E)
                res = _amax(r)
                if not (res < np.inf and _amax(phi) < np.inf):
                    res = np.nan
                    break
                done = small and _amax(phi) <= max(tol, 1e-12)
                if done or it == max_iter:
                    if not done:
                        break
                elif not have or (state[0] == 0 and it - k0 == SLOW):
                    if state[0] == 0 and not have:   # analytic: K, D and the velocity terms, by blocks
                        _block_tangent(tag, model, x, xd, xdd, lam, M, KC, Jc, gp / bp, 1.0 / bp, Hinv, wts, Y, Sc)
                        Jt[:] = Jc
                    else:                            # S = [[M + K_t/β' + (γ'/β') C_t, Φ_xᵀ], [Φ_x, 0]],
                        state[0] = 1                 # K_t, C_t by central differences of r in x, ẋ
                        S[:] = 0.0                   # (Φ_xᵀ λ does not depend on ẋ)
                        put(S, 0, 0, M, 1.0)
                        put_t(S, 0, n, Jc)
                        put(S, n, 0, Jc, 1.0)
                        Mw, fw, pw, Jw = np.empty((n, n)), np.empty(n), np.empty(nc), np.empty((nc, n))
                        for i in range(n):
                            xi, vi = x[i], xd[i]
                            dx, dv = 1e-7 * max(1.0, abs(xi)), 1e-7 * max(1.0, abs(vi))
                            x[i] = xi + dx
                            rp = _evaluate(tag, loads, model, x, xd, xdd, lam, drive, Mw, fw, pw, Jw, E)
                            x[i] = xi - dx
                            rm = _evaluate(tag, loads, model, x, xd, xdd, lam, drive, Mw, fw, pw, Jw, E)
                            x[i] = xi
                            xd[i] = vi + dv
                            vp = _evaluate(tag, loads, model, x, xd, xdd, lam, drive, Mw, fw, pw, none, E)
                            xd[i] = vi - dv
                            vn = _evaluate(tag, loads, model, x, xd, xdd, lam, drive, Mw, fw, pw, none, E)
                            xd[i] = vi
                            for k in range(n):
                                S[k, i] += (rp[k] - rm[k]) / (2 * dx) / bp + (gp / bp) * (vp[k] - vn[k]) / (2 * dv)
                        Sinv[:] = _inverse(S)
                    have = True
                    k0 = it
                # Newton update; once converged, the residual at hand still buys one more (the
                # analytic tangent converges linearly, so this takes the last error from tol·rate
                # down to round-off at no extra evaluation)
                for i in range(n):
                    rhs[i] = -r[i] / bp
                for i in range(nc):
                    rhs[n + i] = -phi[i]
                if state[0] == 0:
                    ddx, ddl = _block_solve(tag, model, Hinv, wts, Jt, Y, Sc, rhs[:n], rhs[n:])
                else:
                    d = mv(Sinv, rhs)
                    ddx, ddl = d[:n], d[n:]
                for i in range(n):
                    x[i] += ddx[i]
                    xd[i] += gp * ddx[i]
                    xdd[i] += bp * ddx[i]
                for i in range(nc):
                    lam[i] += bp * ddl[i]
                if done:
                    if state[0] == 1 and it - k0 > SLOW:
                        state[0] = 0                 # the kept tangent is stale: analytic again
                    converged = True
                    its[step] = it + 1
                    break
                small = _amax(ddx) <= tol * max(1.0, _amax(x))
            if converged:
                break
        if not converged:
            return step, res
        _project_velocity(proj, tag, model, x, xd, drive, rates[step], M, Jc)
        ca = (1 - af) / (1 - am)
        for i in range(n):
            xn[i], xdn[i], xddn[i], an[i] = x[i], xd[i], xdd[i], a[i] + ca * xdd[i]
            X[step, i], V[step, i] = x[i], xd[i]
            last[0, i], last[1, i] = xddn[i], an[i]
        for i in range(nc):
            lamn[i] = lam[i]
            L[step, i] = lam[i]
    return drives.shape[0], res


_NONE1, _NONE2, _NOINT = np.empty(0), np.empty((0, 0)), np.empty(0, np.int64)


def evaluate_args(sw, I, F, X, V, A, L, drives, M, f, phi, Jc, E, res):
    """The arguments of run(EVALUATE) with the system's switches sw (`switches`); unused ones empty."""
    return (*sw, EVALUATE, I, F, drives, _NONE2, X, V, A, L, _NONE1, _NONE1, _NONE1, _NONE1, _NONE1, _NONE1,
            0, _NONE2, _NONE2, _NOINT, _NOINT, _NONE2, M, f, phi, Jc, E, res)


def evaluate(*args):
    """run(EVALUATE) (arguments: evaluate_args)."""
    return run(*evaluate_args(*args))


def ga_steps(sw, I, F, drives, rates, x0, xd0, xdd0, a0, lam0, par, max_iter, KC, Sinv, state, X, V, L, its, last):
    """run(STEPS) with the system's switches sw (`switches`); unused arguments empty."""
    return run(*sw, STEPS, I, F, drives, rates, X, V, _NONE2, L, x0, xd0, xdd0, a0, lam0, par, max_iter, KC,
               Sinv, state, its, last, _NONE2, _NONE1, _NONE1, _NONE2, _NONE2, _NONE1)


# ---------------------------------------------------------------- compiling once (Python)

def signatures(sw) -> list:
    """(kernel, argument types) of every compiled kernel that Python calls in a run of a system
    with switches sw (`switches`): evaluation and steps, frame and marker histories, the load
    factors of the error estimate, the rotation helpers. numba compiles for types alone, so
    zero-size stand-ins of each argument's dtype and rank give them; the switches are the
    only arguments whose type differs between systems."""
    tag = sw[0]
    i1, f1, f2, k = np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 0)), 0
    calls = [(run, evaluate_args(sw, i1, f1, f2, f2, f2, f2, f2, f2, f1, f1, f2, f2, f1)),
             (frame_history, (tag, i1, f1, f2, k)),
             (marker_history, (tag, i1, f1, f2, k, f1, f2)),
             (load_factors, (tag, i1, f1, k, f1, f1, f1, f1, f2, k)),
             (marker_position, (f1, f2, f1, f2, f1)), (rotation_matrix, (f1,)), (G_bar, (f1,)), (cross, (f1, f1)),
             (rot2, (0.0,))]
    return [(d, tuple(d.typeof_pyval(a) for a in args)) for d, args in calls]


def _compiled_or_cached(d, sig) -> bool | None:
    """Whether dispatcher d needs no compile for argument types sig: already compiled in this
    process, or in numba's cache (looked up as the dispatcher itself does: the key of the types
    in the cache index); None if that cannot be told."""
    try:
        if sig in d.overloads:
            return True
        cache = d._cache
        return cache._index_key(sig, d.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:                     # pragma: no cover - numba internals of another version
        return None


def compiled(sws) -> bool:
    """Whether every kernel for each of the switches `sws` is compiled or in numba's cache (no
    numba: True, nothing to compile)."""
    return not COMPILED or all(_compiled_or_cached(d, sig) for sw in sws for d, sig in signatures(sw))


def warm_up(sws, before=None) -> float | None:
    """Compile, or load from numba's cache, every kernel for each of the switches `sws`.
    `before()` is called first when a kernel is known to be missing from numba's cache.
    Returns the seconds spent if numba compiled anything (its dispatchers' cache-miss counts
    tell), else None."""
    if not COMPILED:
        return None
    calls = [c for sw in sws for c in signatures(sw)]
    if before is not None and any(_compiled_or_cached(d, sig) is False for d, sig in calls):
        before()
    dispatchers = {id(d): d for d, _ in calls}.values()
    misses = sum(sum(d.stats.cache_misses.values()) for d in dispatchers)
    t0 = time.perf_counter()
    for d, sig in calls:
        d.compile(sig)
    dt = time.perf_counter() - t0
    return dt if sum(sum(d.stats.cache_misses.values()) for d in dispatchers) > misses else None
