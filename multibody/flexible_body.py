"""One floating-frame body from its reduced invariants (DESIGN.md section 2): the mass matrix,
the quadratic velocity vector, gravity, elastic and damping forces, energy and momentum.

A point of the body: r = R + A ū, ū = x̄ + Φ q (body frame). Velocities are v = [Ṙ, ω̄, q̇]
(world translation, body-frame angular velocity, modal rates). With the invariants
  S(q)  = s0 + I3 q                                   first moment ∫ρ ū dV
  B_kl  = P1[k,l] + qᵀ P2[k,l]         (m,)            ∫ρ u_k Φ_l dV
  P_kl  = P0 + P1[k,l]q + P1[l,k]q + qᵀP2[k,l]q        ∫ρ u_k u_l dV,  J = tr(P) I − P
the virtual work of the inertia forces ∫ρ δrᵀ r̈ dV gives M(q) v̇ + Q_v(q, v) with
  M = [[m I, −A[S]×, A I3], [·, J, m_ωf], [·, ·, M_qq]],  m_ωf[a] = ε_abc B_bc,  M_qq = Σ_k P2[k,k]
  Q_v,R = A(ω×(ω×S) + 2 ω×(I3 q̇))
  Q_v,ω = ω×(Jω) + 2(ω tr(Q_uw) − Q_uwᵀ ω),        Q_uw[k,l] = B_kl·q̇
  Q_v,q = Σ_kl ω_k ω_l B_kl − |ω|² Σ_k B_kk + 2 Σ_a ω_a q̇ᵀ W_a,   W_a = ε_abc P2[b,c]
(Shabana, Dynamics of Multibody Systems, ch. 5, written with the invariants.)
"""
from __future__ import annotations

import numpy as np

from ffrf.rom import ROM

from .rotations import cross, skew

_CYCLIC = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


class FlexibleBody:
    """Reduced invariants of one body; m = 0 modes makes it a rigid body."""

    def __init__(self, rom: ROM):
        inv = rom.invariants
        self.rom = rom
        self.name = rom.name
        self.mass = float(inv["mass"])
        self.s0 = np.asarray(inv["s0"], float)
        self.I3 = np.asarray(inv["I3"], float).reshape(3, -1)
        self.m = self.I3.shape[1]
        m = self.m
        self.P0 = np.asarray(inv["P0"], float)
        self.P1 = np.asarray(inv["P1"], float).reshape(3, 3, m)
        self.P2 = np.asarray(inv["P2"], float).reshape(3, 3, m, m)
        self.M_qq = self.P2[0, 0] + self.P2[1, 1] + self.P2[2, 2]
        self.W = np.array([self.P2[b, c] - self.P2[c, b] for _, b, c in _CYCLIC]).reshape(3, m, m)
        self.K = np.asarray(rom.K, float).reshape(m, m)
        self.D = np.asarray(rom.D, float).reshape(m, m)

    # --- q-dependent inertia terms -------------------------------------------------------------

    def first_moment(self, q):
        return self.s0 + self.I3 @ q

    def B(self, q):
        return self.P1 + np.einsum("klij,i->klj", self.P2, q) if self.m else np.zeros((3, 3, 0))

    def second_moments(self, q, B=None):
        if not self.m:
            return self.P0
        B = self.B(q) if B is None else B
        # ∫ρ u_k u_l = ∫ρ u_k x̄_l + B_kl·q = P0 + P1[l,k]·q + B_kl·q
        P = self.P0 + np.einsum("klj,j->kl", B, q) + np.einsum("lkj,j->kl", self.P1, q)
        return 0.5 * (P + P.T)

    def inertia(self, q, B=None):
        P = self.second_moments(q, B)
        return np.trace(P) * np.eye(3) - P

    @staticmethod
    def _eps_contract(B):
        """m_ωf[a] = ε_abc B_bc."""
        return np.array([B[b, c] - B[c, b] for _, b, c in _CYCLIC])

    def mass_matrix(self, A, q):
        """M(q) (6+m square) in v = [Ṙ, ω̄, q̇]."""
        m = self.m
        B = self.B(q)
        S = self.first_moment(q)
        M = np.zeros((6 + m, 6 + m))
        M[:3, :3] = self.mass * np.eye(3)
        M[:3, 3:6] = -A @ skew(S)
        M[3:6, 3:6] = self.inertia(q, B)
        if m:
            M[:3, 6:] = A @ self.I3
            M[3:6, 6:] = self._eps_contract(B)
            M[6:, 6:] = self.M_qq
        M[3:, :3] = M[:3, 3:].T
        M[6:, 3:6] = M[3:6, 6:].T
        return M

    def quadratic_velocity(self, A, q, w, qd):
        """Q_v(q, v): the velocity-dependent inertia terms, on the left-hand side."""
        m = self.m
        S = self.first_moment(q)
        B = self.B(q)
        J = self.inertia(q, B)
        Qv = np.zeros(6 + m)
        I3qd = self.I3 @ qd
        Qv[:3] = A @ (cross(w, cross(w, S)) + 2.0 * cross(w, I3qd))
        Qv[3:6] = cross(w, J @ w)
        if m:
            Quw = B @ qd                                   # (3, 3): B_kl · q̇
            Qv[3:6] += 2.0 * (w * np.trace(Quw) - Quw.T @ w)
            Qv[6:] = (np.einsum("k,l,klj->j", w, w, B) - (w @ w) * (B[0, 0] + B[1, 1] + B[2, 2])
                      + 2.0 * np.einsum("a,i,aij->j", w, qd, self.W))
        return Qv

    def gravity(self, A, q, g):
        """Generalised gravity force: ∫ρ δrᵀ g dV = [m g, S × Aᵀg, I3ᵀ Aᵀg]."""
        gb = A.T @ g
        return np.concatenate([self.mass * g, cross(self.first_moment(q), gb), self.I3.T @ gb])

    def elastic(self, q, qd):
        """Elastic and damping forces K q + D q̇ on the modal coordinates (left-hand side)."""
        return self.K @ q + self.D @ qd

    # --- energies and momenta ------------------------------------------------------------------

    def kinetic_energy(self, A, q, v):
        return 0.5 * v @ self.mass_matrix(A, q) @ v

    def potential_energy(self, R, A, q, g):
        return -g @ (self.mass * R + A @ self.first_moment(q))

    def elastic_energy(self, q):
        return 0.5 * q @ self.K @ q

    def momentum(self, R, A, q, v):
        """Linear and angular momentum (about the world origin), world frame."""
        Rd, w, qd = v[:3], v[3:6], v[6:]
        S = self.first_moment(q)
        L = self.mass * Rd + A @ (cross(w, S) + self.I3 @ qd)
        B = self.B(q)
        H_body = self.inertia(q, B) @ w + (self._eps_contract(B) @ qd if self.m else 0.0)
        H = cross(R, L) + cross(A @ S, Rd) + A @ H_body
        return L, H
