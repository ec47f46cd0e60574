"""The assembled system: M(x), f(x, ẋ), Φ and Φ_x of all bodies, loads and joints, and the
histories of frames and markers (multibody/system.py, multibody/planar.py).
"""
from __future__ import annotations

import numpy as np

from .core import entry, jit
from .algebra import put, rot2, rotation_matrix
from .bodies import _bodies2, _bodies3, _frames3, _kinetic2, _kinetic3, body_work
from .markers import marker_position
from .pattern import add_jacobian_t_times, clear_jacobian, mass_times
from .joints import _joints2, _joints3
from .loads import SPRING, _gravity2, _gravity3, _loads2, _loads3, _potential
from .stiffening import _stiffening, _stiffening_energy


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
def _evaluate(tag, loads, model, rb, x, xd, xdd, lam, drive, M, f, phi, Jc, E, As, Gs, wk, r):
    """M(x), f(x, ẋ) of M ẍ + Φ_xᵀ λ = f, Φ(x, t) and (unless Jc is empty) Φ_x, into the
    buffers, whose entries off the blocks of bodies and rows (rb: pattern.row_bodies) must be
    zero; r = M ẍ − f + Φ_xᵀ λ into r, which it returns. With a 3-vector E also the energies:
    kinetic ½ ẋᵀ M ẋ, potential (gravity and loads), elastic. Work arrays (work_arrays): As, Gs
    (3-D: nb x 3 x 3, nb x 3 x 4), the bodies' frames at x on return, and wk."""
    clear_jacobian(tag, model, rb, Jc)
    if tag.ndim == 2:
        _bodies2(model, x, xd, M, f)
        _gravity2(model, x, f)
        if loads.ndim >= 2:
            _loads2(loads, model, x, xd, f)
        _joints2(model, x, drive, phi, Jc)
    else:
        _frames3(model, x, As, Gs)
        _bodies3(model, As, Gs, x, xd, M, f, wk)
        _gravity3(model, As, Gs, x, f)
        if loads.ndim >= 2:
            _loads3(loads, model, As, Gs, x, xd, f)
        _joints3(model, As, Gs, x, drive, phi, Jc, wk)
    _stiffening(tag, model, x, xd, xdd, lam, Jc, f)
    mass_times(tag, model, M, xdd, r)
    for i in range(r.size):
        r[i] -= f[i]
    if Jc.shape[0] > 0:
        add_jacobian_t_times(tag, model, rb, Jc, lam, r)
    if E.size == 3:
        _energies(tag, loads, model, As, Gs, x, xd, E, wk)
    return r


@jit
def _energies(tag, loads, model, As, Gs, x, xd, E, wk):
    """E = (kinetic ½ ẋᵀ M ẋ, potential of gravity and loads, elastic) at (x, ẋ) (As, Gs: the 3-D
    bodies' frames, _frames3; planar: unused; wk: bodies.body_work)."""
    E[0] = _kinetic2(model, x, xd) if tag.ndim == 2 else _kinetic3(model, As, Gs, x, xd, wk)
    E[1], E[2] = _potential(tag, loads, model, As, Gs, x)
    T, V = _stiffening_energy(tag, model, x, xd)
    E[0] += T
    E[1] += V


@jit
def work_arrays(tag, model):
    """Work arrays of _evaluate: the 3-D bodies' frames A (nb, 3, 3) and Ḡ (nb, 3, 4), and the
    work vector of the 3-D body kernels and joints (bodies.body_work, joints._marker_jacobians;
    planar: all empty)."""
    nb = model.bi.shape[0] if tag.ndim != 2 else 0
    size = 0
    for b in range(nb):
        size = max(size, body_work(model.bi[b, 1]), 24 * (7 + model.bi[b, 1]))
    return np.empty((nb, 3, 3)), np.empty((nb, 3, 4)), np.empty(size)


@jit
def _energies_and_residual(tag, loads, model, x, xd, drive, phi, E, As, Gs, wk, none):
    """The energies (_energies) and Φ (no Φ_x; none: an empty (0, n) array) of one state, for a
    run's history: no forces. As, Gs, wk: work arrays (work_arrays)."""
    if tag.ndim == 2:
        _joints2(model, x, drive, phi, none)
    else:
        _frames3(model, x, As, Gs)
        _joints3(model, As, Gs, x, drive, phi, none, wk)
    _energies(tag, loads, model, As, Gs, x, xd, E, wk)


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
