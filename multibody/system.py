"""The assembled multibody system: coordinates x = [R, p, q] per body (Euler parameters p),
the mass matrix and forces in x, and the constraints (joints, drives, |p| = 1).

With v = L ẋ, L = diag(I, 2Ḡ, I) (ω̄ = 2Ḡṗ, and ω̄̇ = 2Ḡp̈ since Ḡ̇ṗ = 0), the equations of
motion of DESIGN.md's FFRF bodies read
  Lᵀ M L ẍ + Φ_xᵀ λ = Lᵀ (Q_ext − Q_v) − [0, 0, K q + D q̇],   Φ(x, t) = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .flexible_body import FlexibleBody
from .rotations import G_bar, rotation_matrix


@dataclass
class BodyState:
    R: np.ndarray
    p: np.ndarray
    q: np.ndarray
    A: np.ndarray


class System:
    def __init__(self, bodies: list[FlexibleBody], joints: list, gravity, names: list[str]):
        self.bodies, self.joints, self.names = bodies, joints, names
        self.g = np.asarray(gravity, float)
        sizes = [7 + b.m for b in bodies]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n = int(self.offsets[-1])
        self.n_normalization = len(bodies)          # the |p|² − 1 rows, after the joints
        self.n_constraints = sum(j.n for j in joints) + self.n_normalization

    def slices(self, i):
        return slice(self.offsets[i], self.offsets[i + 1])

    def state(self, x):
        out = []
        for i in range(len(self.bodies)):
            xi = x[self.slices(i)]
            p = xi[3:7]
            out.append(BodyState(xi[:3], p, xi[7:], rotation_matrix(p)))
        return out

    def body_velocities(self, x, xd):
        """v = [Ṙ, ω̄, q̇] per body."""
        vs = []
        for i in range(len(self.bodies)):
            xi, vi = x[self.slices(i)], xd[self.slices(i)]
            vs.append(np.concatenate([vi[:3], 2.0 * G_bar(xi[3:7]) @ vi[3:7], vi[7:]]))
        return vs

    def mass_and_forces(self, x, xd, t):
        """Mass matrix Lᵀ M L and the right-hand side Lᵀ(Q_ext − Q_v) − [0, 0, Kq + Dq̇]."""
        M = np.zeros((self.n, self.n))
        f = np.zeros(self.n)
        st = self.state(x)
        vs = self.body_velocities(x, xd)
        for i, (b, s, v) in enumerate(zip(self.bodies, st, vs)):
            sl = self.slices(i)
            Mb = b.mass_matrix(s.A, s.q)
            Q = b.gravity(s.A, s.q, self.g) - b.quadratic_velocity(s.A, s.q, v[3:6], v[6:])
            Q[6:] -= b.elastic(s.q, v[6:])
            G2 = 2.0 * G_bar(s.p)
            L = np.zeros((6 + b.m, 7 + b.m))
            L[:3, :3] = np.eye(3)
            L[3:6, 3:7] = G2
            L[6:, 7:] = np.eye(b.m)
            M[sl, sl] = L.T @ Mb @ L
            f[sl] = L.T @ Q
        return M, f

    def constraints(self, x, t, with_jacobian=True):
        """Φ (nc,) and Φ_x (nc x n): joints, then |p|² − 1 of every body."""
        st = self.state(x)
        phi = np.zeros(self.n_constraints)
        J = np.zeros((self.n_constraints, self.n)) if with_jacobian else None
        row = 0
        for joint in self.joints:
            val, blocks = joint.evaluate(st, t, with_jacobian)
            phi[row:row + joint.n] = val
            if with_jacobian:
                for i, B in blocks.items():
                    J[row:row + joint.n, self.slices(i)] += B
            row += joint.n
        for i, s in enumerate(st):
            phi[row] = s.p @ s.p - 1.0
            if with_jacobian:
                J[row, self.offsets[i] + 3:self.offsets[i] + 7] = 2.0 * s.p
            row += 1
        return phi, J

    def normalization_gamma(self, xd):
        """γ of the |p|² − 1 rows: d²/dt²(pᵀp) = 2ṗᵀṗ + 2pᵀp̈ = 0  =>  2pᵀp̈ = −2|ṗ|²."""
        return np.array([-2.0 * xd[o + 3:o + 7] @ xd[o + 3:o + 7] for o in self.offsets[:-1]])

    def frames(self, x):
        return [(s.R, s.A) for s in self.state(x)]

    def energies(self, x, xd):
        st, vs = self.state(x), self.body_velocities(x, xd)
        kin = sum(b.kinetic_energy(s.A, s.q, v) for b, s, v in zip(self.bodies, st, vs))
        pot = sum(b.potential_energy(s.R, s.A, s.q, self.g) for b, s in zip(self.bodies, st))
        ela = sum(b.elastic_energy(s.q) for b, s in zip(self.bodies, st))
        return kin, pot, ela

    def momentum(self, x, xd):
        L, H = np.zeros(3), np.zeros(3)
        for b, s, v in zip(self.bodies, self.state(x), self.body_velocities(x, xd)):
            l, h = b.momentum(s.R, s.A, s.q, v)
            L, H = L + l, H + h
        return L, H
