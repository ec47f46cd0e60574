"""The packed model the kernels read, and how they are compiled.

The Python classes pack a scene once into two flat arrays (I, F) (`pack`); `_model(I, F)` gives
the kernels a Model of views into them. `jit` / `entry` compile with numba when it is importable;
else the same source runs as Python with numpy.
"""
from __future__ import annotations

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


# Dense inverses and solves (the bodies' blocks, the finite-difference tangent, a one-body
# projection) go to LAPACK through numpy.linalg in both paths: its glue costs a few seconds of
# compile once, hand-written loops cost far more per step on large blocks (bench/RESULTS.md,
# "Multibody step cost").
_inverse, _solve = np.linalg.inv, np.linalg.solve


# Views of the packed model's stretches (I, F and their parts) as vectors and matrices (C order),
# made from the data pointer with no owner (no meminfo): numba's reference counting (an atomic
# add and subtract on the owner's count for every view made and dropped) was a third of a
# step's time, and the kernels cut the packed records into some fifty views per residual. Only
# for I and F, which the caller holds for the whole call and no kernel returns: a view of a
# temporary would outlive it.
if COMPILED:
    from numba.core import cgutils, types
    from numba.core.errors import TypingError
    from numba.extending import intrinsic
    from numba.np.arrayobj import make_array, populate_array

    @intrinsic
    def _view(typingctx, a, o, shape):
        """a[o:o + prod(shape)] (a 1-D C-contiguous array) as a C-order array of that shape, unowned."""
        if not (isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"):
            raise TypingError(f"_view: a 1-D C-contiguous array, not {a}")
        nd = len(shape) if isinstance(shape, types.BaseTuple) else 1
        out_t = types.Array(a.dtype, nd, "C")

        def codegen(context, builder, sig, args):
            src = make_array(sig.args[0])(context, builder, args[0])
            out = make_array(out_t)(context, builder)
            dims = cgutils.unpack_tuple(builder, args[2]) if nd > 1 or isinstance(sig.args[2], types.BaseTuple) \
                else [args[2]]
            tys = sig.args[2].types if isinstance(sig.args[2], types.BaseTuple) else [sig.args[2]]
            dims = [context.cast(builder, v, t, types.intp) for v, t in zip(dims, tys)]
            itemsize = context.get_abi_sizeof(context.get_data_type(a.dtype))
            strides, step = [], cgutils.intp_t(itemsize)
            for dim in reversed(dims):
                strides.append(step)
                step = builder.mul(step, dim)
            strides.reverse()
            off = context.cast(builder, args[1], sig.args[1], types.intp)
            populate_array(out, data=builder.gep(src.data, [off]), shape=dims, strides=strides,
                           itemsize=cgutils.intp_t(itemsize), meminfo=None)
            return out._getvalue()
        return out_t(a, o, shape), codegen

    @intrinsic
    def unowned(typingctx, a):
        """a itself without its owner: no reference counting where it is passed. The owner must
        stay alive (referenced) for as long as the view is used (see `kept`)."""
        if not isinstance(a, types.Array):
            raise TypingError(f"unowned: an array, not {a}")

        def codegen(context, builder, sig, args):
            src = make_array(sig.args[0])(context, builder, args[0])
            out = make_array(sig.return_type)(context, builder)
            populate_array(out, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize,
                           meminfo=None)
            return out._getvalue()
        return a(a), codegen

    @jit
    def flat(a, o, n):
        """a[o:o + n], unowned."""
        return _view(a, o, (n,))

    @jit
    def rows(a, o, r, c):
        """a[o:o + r·c] as an (r, c) view, unowned."""
        return _view(a, o, (r, c))

    @jit
    def rows3(a, o, k, r, c):
        """a[o:o + k·r·c] as a (k, r, c) view, unowned."""
        return _view(a, o, (k, r, c))
else:
    def unowned(a):
        return a

    def flat(a, o, n):
        return a[o:o + n]

    def rows(a, o, r, c):
        return a[o:o + r * c].reshape(r, c)

    def rows3(a, o, k, r, c):
        return a[o:o + k * r * c].reshape(k, r, c)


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
def kept(*owners):
    """Nothing: called after the last use of views made `unowned`, it keeps their owners alive
    until then (numba frees an array after the last statement that names it)."""
    return len(owners)


@jit
def _model(I, F):
    nb, nk, nj, nl = I[3], I[4], I[5], I[6]
    o = 12
    bi = rows(I, o, nb, 3)
    o += 3 * nb
    mi = rows(I, o, nk, 4)
    o += 4 * nk
    ji = rows(I, o, nj, 7)
    o += 7 * nj
    li = rows(I, o, nl, 4)
    e0 = I[7]
    e1 = e0 + I[8]
    e2 = e1 + I[9]
    e3 = e2 + I[10]
    return Model(I[1], I[2], flat(F, 0, e0), bi, flat(F, e0, e1 - e0), mi, flat(F, e1, e2 - e1), ji,
                 flat(F, e2, e3 - e2), li, flat(F, e3, I[11]))


@jit
def _cases_at(o, m, d, nw):
    """Where the count of geometric stiffening cases sits in the record at o (the layout of pack_body)."""
    return o + 1 + d + d * d + d * m + d * d * m + d * d * m * m + (3 + nw) * m * m


@jit
def _body_record(bf, o, m, d, nw):
    """mass, s0, P0, I3, P1, P2q, M_qq, W, K, D, K̂_G of the record at o (d components; W: nw·m
    columns; K̂_G (ncases, m, m), ncases = 0 without geometric stiffening): the layout of pack_body."""
    mass = bf[o]
    o += 1
    s0 = bf[o:o + d]
    P0 = rows(bf, o + d, d, d)
    o += d + d * d
    I3 = rows(bf, o, d, m)
    o += d * m
    P1 = rows(bf, o, d * d, m)
    o += d * d * m
    P2q = rows(bf, o, m, d * d * m)
    o += d * d * m * m
    Mqq = rows(bf, o, m, m)
    o += m * m
    W = rows(bf, o, m, nw * m)
    o += nw * m * m
    K = rows(bf, o, m, m)
    o += m * m
    D = rows(bf, o, m, m)
    o += m * m
    nc = int(bf[o])                                          # geometric stiffening cases
    KG = rows3(bf, o + 1, nc, m, m)
    return mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG


@jit
def _marker_record(mf, o, m, d, nr):
    """x̄ (d), Φ_t (d, m), Φ_r (nr, m)."""
    return mf[o:o + d], rows(mf, o + d, d, m), rows(mf, o + d + d * m, nr, m)
