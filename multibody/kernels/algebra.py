"""Small dense algebra and rotations: modal-size products, 3-vectors and Euler parameters.

Written for the compiler: loops and scalar 3-vector code instead of numpy array expressions,
whose generic broadcasting costs numba ~1000 lines of LLVM IR each and an allocation per use;
3-vectors are tuples (registers, not the heap). Rotations: multibody/rotations.py.
"""
from __future__ import annotations

import numpy as np

from .core import COMPILED, entry, jit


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
def lu_in_place(A, piv):
    """A = P L U in place by Gaussian elimination with partial (row) pivoting (Golub & Van
    Loan, Matrix Computations, 4th ed., algorithm 3.4.1): L unit lower below the diagonal, U
    on and above it, piv[k] the row swapped with row k at step k. n³/3 multiply-adds, a third
    of an explicit inverse's, and no work arrays."""
    n = A.shape[0]
    for k in range(n):
        p, big = k, abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                p, big = i, abs(A[i, k])
        if not big > 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        piv[k] = p
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            li = A[i, k] * inv
            A[i, k] = li
            if li != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= li * A[k, j]


@jit
def lu_solve(A, piv, x):
    """x ← A⁻¹ x from lu_in_place's factors: the row swaps, L y = x forwards, U x = y backwards."""
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        s = x[i]
        for j in range(i):
            s -= A[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]


@jit
def _amax(v):
    """max |v_i| (0 for an empty v)."""
    s = 0.0
    for i in range(v.size):
        a = abs(v[i])
        if a > s or a != a:               # NaN propagates
            s = a
    return s


@entry
def cross(a, b):
    """a × b for 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@jit
def rotation_into(A, p):
    """A = A(p) = (e0² − eᵀe) I + 2 e eᵀ + 2 e0 [e]× into the 3 x 3 A."""
    e0, e1, e2, e3 = p[0], p[1], p[2], p[3]
    c = e0 * e0 - e1 * e1 - e2 * e2 - e3 * e3
    A[0, 0], A[0, 1], A[0, 2] = c + 2 * e1 * e1, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)
    A[1, 0], A[1, 1], A[1, 2] = 2 * (e2 * e1 + e0 * e3), c + 2 * e2 * e2, 2 * (e2 * e3 - e0 * e1)
    A[2, 0], A[2, 1], A[2, 2] = 2 * (e3 * e1 - e0 * e2), 2 * (e3 * e2 + e0 * e1), c + 2 * e3 * e3


@jit
def G_bar_into(G, p):
    """G = Ḡ(p) = [−e, −[e]× + e0 I] into the 3 x 4 G."""
    e0, e1, e2, e3 = p[0], p[1], p[2], p[3]
    G[0, 0], G[0, 1], G[0, 2], G[0, 3] = -e1, e0, e3, -e2
    G[1, 0], G[1, 1], G[1, 2], G[1, 3] = -e2, -e3, e0, e1
    G[2, 0], G[2, 1], G[2, 2], G[2, 3] = -e3, e2, -e1, e0


@entry
def rotation_matrix(p):
    """A(p) (rotation_into)."""
    A = np.empty((3, 3))
    rotation_into(A, p)
    return A


@entry
def G_bar(p):
    """Ḡ(p) (G_bar_into)."""
    G = np.empty((3, 4))
    G_bar_into(G, p)
    return G


@jit
def mm_into(out, A, B, s):
    """out = s A B."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] = s * acc


@jit
def vm_into(out, x, A):
    """out = xᵀ A (= Aᵀ x)."""
    for j in range(A.shape[1]):
        out[j] = 0.0
    for i in range(A.shape[0]):
        xi = x[i]
        for j in range(A.shape[1]):
            out[j] += xi * A[i, j]


@jit
def mv_into(out, A, x):
    """out = A x."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@jit
def _a_skew_into(out, A, v, s):
    """out = s A [v]× (3 x 3); column j is A (v × e_j)."""
    for i in range(3):
        out[i, 0] = s * (A[i, 1] * v[2] - A[i, 2] * v[1])
        out[i, 1] = s * (A[i, 2] * v[0] - A[i, 0] * v[2])
        out[i, 2] = s * (A[i, 0] * v[1] - A[i, 1] * v[0])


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
