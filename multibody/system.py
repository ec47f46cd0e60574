"""The assembled multibody system: coordinates x = [R, p, q] per body (Euler parameters p),
the mass matrix and forces in x, and the constraints (joints, drives, |p| = 1).

With v = L ẋ, L = diag(I, 2Ḡ, I) (ω̄ = 2Ḡṗ, and ω̄̇ = 2Ḡp̈ since Ḡ̇ṗ = 0), the equations of
motion of the FFRF bodies of docs/theory.md section 4 read
  Lᵀ M L ẍ + Φ_xᵀ λ = Lᵀ (Q_ext − Q_v) − [0, 0, K q + D q̇],   Φ(x, t) = 0.
The system packs bodies, joints and loads once into a kernels.Model; every evaluation is a
compiled kernel (multibody/kernels/).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contracts.rom import INERTIAL_CASES

from . import kernels
from .rotations import G_bar


@dataclass
class BodyState:
    R: np.ndarray
    p: np.ndarray
    q: np.ndarray
    A: np.ndarray


def _v(a):
    return np.ascontiguousarray(a, dtype=float)


def pack_model(planar: bool, bodies, joints, loads, gravity, n_rigid: int, n_normalization: int):
    """Bodies, joints and loads as the flat tables of kernels.Model, packed into (I, F)."""
    bi, bf, off, c = [], [], 0, 0
    for b in bodies:
        bi.append((c, b.m, off))
        bf.append(b.record)
        off += b.record.size
        c += n_rigid + b.m
    markers, index = [], {}

    def marker(mk):
        if id(mk) not in index:
            index[id(mk)] = len(markers)
            markers.append(mk)
        return index[id(mk)]

    ji, jf, row, off = [], [], 0, 0
    for j in joints:
        rec = j.record()
        ji.append((j.slides, j.drive is not None, marker(j.m1), marker(j.m2), row, off, j.conditions))
        jf.append(rec)
        row, off = row + j.n, off + rec.size
    li, lf, off = [], [], 0
    for ld in loads:
        rec = ld.record()
        ends = ld.markers()
        li.append((ld.code, marker(ends[0]), marker(ends[1]) if len(ends) > 1 else -1, off))
        lf.append(rec)
        off += rec.size
    mi, mf, off = [], [], 0
    for mk in markers:
        rec = mk.record()
        mi.append((-1 if mk.body is None else mk.body, mk.Phi_t.shape[1], off, mk.group))
        mf.append(rec)
        off += rec.size

    def floats(parts):
        return np.concatenate([np.zeros(0)] + list(parts))

    return kernels.pack(planar, c, row + n_normalization, gravity, bi, floats(bf), mi, floats(mf), ji, floats(jf),
                        li, floats(lf))


class System:
    n_rigid = 7                                     # R, p per body, then its modal coordinates

    def __init__(self, bodies: list, joints: list, gravity, names: list[str], loads=()):
        self.bodies, self.joints, self.names, self.loads = bodies, joints, names, list(loads)
        self.g = np.asarray(gravity, float)
        sizes = [self.n_rigid + b.m for b in bodies]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n = int(self.offsets[-1])
        self._init_constraints()
        self.planar = self.n_rigid == 3
        self.tag = kernels.PLANAR if self.planar else kernels.SPATIAL      # selects the kernels' code
        self.use_projection(False)
        self.model = pack_model(self.planar, bodies, joints, self.loads, self.g, self.n_rigid,
                                self.n_normalization)                       # (I, F), see kernels.pack
        self._driven = [(k, j.drive) for k, j in enumerate(joints) if j.drive is not None]
        self._no_drive = np.zeros(len(joints))

    def use_projection(self, project: bool):
        """Compile the kernels with (or without) the velocity projection of kernels.run's steps."""
        self.switches = kernels.switches(self.planar, [ld.code for ld in self.loads], project)

    def _init_constraints(self):
        self.n_normalization = len(self.bodies)     # the |p|² − 1 rows, after the joints
        self.n_constraints = sum(j.n for j in self.joints) + self.n_normalization

    def with_loads(self, loads):
        """The same system with applied loads (multibody/forces.py) on its right-hand side."""
        return type(self)(self.bodies, self.joints, self.g, self.names, list(self.loads) + list(loads))

    def slices(self, i):
        return slice(self.offsets[i], self.offsets[i + 1])

    def modal_slice(self, i):
        return slice(self.offsets[i] + self.n_rigid, self.offsets[i + 1])

    def drive_angles(self, t):
        """θ_d(t) per joint (0 where not driven)."""
        if not self._driven:
            return self._no_drive
        d = np.zeros(len(self.joints))
        for k, drive in self._driven:
            d[k] = drive(t)
        return d

    def drive_history(self, t):
        """θ_d at the times t (N,) as rows (N, joints): zeros without drives, at no per-time cost."""
        if not self._driven:
            return np.zeros((len(t), len(self.joints)))
        return np.array([self.drive_angles(tk) for tk in t], float).reshape(len(t), len(self.joints))

    def state(self, x):
        out = []
        x = _v(x)
        for i in range(len(self.bodies)):
            xi = x[self.slices(i)]
            p = xi[3:7]
            out.append(BodyState(xi[:3], p, xi[7:], kernels.rotation_matrix(p)))
        return out

    def body_velocities(self, x, xd):
        """v = [Ṙ, ω̄, q̇] per body."""
        vs = []
        for i in range(len(self.bodies)):
            xi, vi = x[self.slices(i)], xd[self.slices(i)]
            vs.append(np.concatenate([vi[:3], 2.0 * G_bar(xi[3:7]) @ vi[3:7], vi[7:]]))
        return vs

    @property
    def stiffened(self) -> bool:
        """Whether a body has geometric stiffening, whose forces depend on ẍ and λ."""
        return any(len(b.K_G) for b in self.bodies)

    def _evaluate(self, x, xd, t, jacobian=False, energies=False, xdd=None, lam=None):
        """kernels.evaluate at (x, ẋ, t): M, f, Φ, Φ_x (or None) and the energies (or None);
        ẍ and λ (default 0) only enter the geometric stiffening factors."""
        n, nc = self.n, self.n_constraints
        M, f, phi = np.empty((n, n)), np.empty(n), np.empty(nc)
        J = np.empty((nc, n)) if jacobian and nc else np.zeros((0, 0))
        E = np.empty((1, 3 if energies else 0))
        xdd = np.zeros((1, n)) if xdd is None else _v(xdd).reshape(1, n)
        lam = np.zeros((1, nc)) if lam is None else _v(lam).reshape(1, nc)
        kernels.evaluate(self.switches, *self.model, _v(x).reshape(1, n), _v(xd).reshape(1, n), xdd, lam,
                         _v(self.drive_angles(t)).reshape(1, len(self.joints)), M, f, phi, J, E, np.empty(1))
        return M, f, phi, (np.zeros((0, n)) if J.size == 0 else J) if jacobian else None, E[0]

    def load_factors(self, i, x, xd, xdd, lam, t, n_cases: int):
        """The factors λ_c (contracts.rom.case_factor) of body i's first n_cases unit load cases
        (contracts.rom.load_cases: geometric stiffening, residual flexibility) at a state. Φ_x
        only where an interface's joint loads are asked for: the inertial cases need none."""
        J = self.constraints(x, t)[1] if n_cases > len(INERTIAL_CASES) else np.zeros((0, 0))
        J = J if J.size else np.zeros((0, 0))
        return kernels.load_factors(self.tag, *self.model, i, _v(x), _v(xd), _v(xdd), _v(lam), _v(J), n_cases)

    def mass_and_forces(self, x, xd, t, xdd=None, lam=None):
        """Mass matrix Lᵀ M L and the right-hand side Lᵀ(Q_ext − Q_v) − [0, 0, Kq + Dq̇]; with
        geometric stiffening, its factors from ẍ and λ (0 when not given)."""
        M, f, _, _, _ = self._evaluate(x, xd, t, lam is not None, xdd=xdd, lam=lam)
        return M, f

    def constraints(self, x, t, with_jacobian=True):
        """Φ (nc,) and Φ_x (nc x n): joints, then |p|² − 1 of every body."""
        _, _, phi, J, _ = self._evaluate(x, np.zeros(self.n), t, bool(with_jacobian))
        return phi, J

    def normalization_gamma(self, xd):
        """γ of the |p|² − 1 rows: d²/dt²(pᵀp) = 2ṗᵀṗ + 2pᵀp̈ = 0  =>  2pᵀp̈ = −2|ṗ|²."""
        return np.array([-2.0 * xd[o + 3:o + 7] @ xd[o + 3:o + 7] for o in self.offsets[:-1]])

    def frames(self, x):
        return [(s.R, s.A) for s in self.state(x)]

    def energies(self, x, xd):
        """Kinetic, potential (gravity and loads), elastic."""
        kin, pot, ela = self._evaluate(x, xd, 0.0, energies=True)[4]
        return kin, pot, ela

    def momentum(self, x, xd):
        """Linear and angular momentum about the world origin, from p = M ẋ = Lᵀ M v per body:
        L = (M v)_R and H = R × L + A (M v)_ω, (M v)_ω = Ḡ (Lᵀ M v)_p / (2|p|²) since Ḡ Ḡᵀ = |p|² I."""
        M = self.mass_and_forces(x, xd, 0.0)[0]
        g = M @ np.asarray(xd, float)
        L, H = np.zeros(3), np.zeros(3)
        for s, o in zip(self.state(x), self.offsets[:-1]):
            l = g[o:o + 3]
            L += l
            H += np.cross(s.R, l) + s.A @ (G_bar(s.p) @ g[o + 3:o + 7]) / (2.0 * (s.p @ s.p))
        return L, H

    # --- a whole run at once (N states as rows) ----------------------------------------------------

    def history(self, t, X, V):
        """Energies (N, 3: kinetic, potential, elastic) and max |Φ| (N,) of N states (rows)."""
        drives = self.drive_history(t)
        N, nc = len(t), self.n_constraints
        E, res = np.empty((N, 3)), np.zeros(N)
        kernels.history(self.switches, *self.model, _v(X), _v(V), drives, np.empty(nc), E, res)
        return E, res

    def frame_history(self, X, i):
        """R (N, 3) and A (N, 3, 3) of body i's frame (planar scenes: in the plane z = 0)."""
        return kernels.frame_history(self.tag, *self.model, _v(X), i)

    def marker_history(self, marker, X):
        """World positions (N, 3) of a marker (planar scenes: z = 0)."""
        return kernels.marker_history(self.tag, *self.model, _v(X), -1 if marker.body is None else marker.body,
                                      marker.x, marker.Phi_t)
