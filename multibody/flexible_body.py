"""One floating-frame body from its reduced invariants (docs/theory.md section 4): the mass matrix,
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
(Shabana, Dynamics of Multibody Systems, ch. 5, written with the invariants.) The terms are
evaluated by kernels.body3_terms (gravity Q_g by kernels/loads.py), ∂Q_v/∂v for the Newton
tangent by kernels.body3_velocity_tangent;
this module holds a body's invariants and packs them.

Geometric stiffening (ROM load cases, docs/rom-format.md): the elastic force becomes
−(K + Σ_c λ_c K̂_G,c) q, with λ_c from the current state (kernels/stiffening.py):
λ = [Aᵀ(R̈ − g), ω̄̇, ω_iω_j (i ≤ j)] for the 12 inertial cases, and for each interface with
load cases the force and moment (body axes, moment about the interface point) of the joints
attached there, from their multipliers: Q = −Φ_xᵀλ restricted to the joint's rows and the
body's coordinates gives F̄ = Aᵀ Q_R and the moment about the origin n̄ = Ḡ Q_p / (2|p|²).
(Wallrapp 1994; Shabana, Dynamics of Multibody Systems, sec. 5.7.) The factors use the ẍ and
λ of the current Newton iterate; the analytic tangent takes Σ λ_c K̂_G,c at the iterate but not
the derivatives of λ_c (lagged), which the mass term dominates at usual steps (h²λ_c|K̂_G| ≪ 1).
Constant forces and torques applied at an interface ([[forces]]) add to its factors; spring–
damper ends do not.
The frame's rotation row gets the inertial cases' reciprocal, the torque of gravity's share
and the Euler terms of the centrifugal cases' inertia change ΔJ but ΔJω̄̇ (docs/theory.md (6.6)):
undriven, a body with only inertial cases keeps its energy up to ∫ω̄ᵀΔJω̄̇ dt, the outputs holding
T_G = ½ω̄ᵀΔJω̄ and V_G = −gᵀA s₂; the joint-reaction cases are still from no potential.
"""
from __future__ import annotations

import numpy as np

from contracts.rom import ROM

from .kernels import pack_body


class FlexibleBody:
    """Reduced invariants of one body; m = 0 modes makes it a rigid body."""

    planar = False

    def __init__(self, rom: ROM):
        inv = rom.invariants
        self.rom = rom
        self.name = rom.name
        self.mass = float(inv["mass"])
        self.m = np.asarray(inv["I3"], float).reshape(3, -1).shape[1]
        m = self.m
        self.K = np.asarray(rom.K, float).reshape(m, m)
        self.D = np.asarray(rom.D, float).reshape(m, m)
        self.K_G = geometric_stiffness(rom)
        self.record = pack_body(self.mass, inv["s0"], inv["P0"], inv["I3"], inv["P1"], inv["P2"], self.K, self.D,
                                self.planar, self.K_G)


# The inertial cases the run-time stiffening leaves out: the angular accelerations (docs/theory.md
# 6). Their factor ω̄̇ follows the modes' own accelerations through the mass coupling, which makes
# −ω̄̇ K̂_G q a non-symmetric coupling of q̈ and q: the stiffened soft pendulum's 32 modes
# fluttered at 1.0–1.25 kHz at every dt tried. Leaving them out moved the bundled scenes'
# deflections by at most 0.03 % (bench/RESULTS.md "The angular-acceleration cases").
UNSTIFFENED_CASES = ("angacc_x", "angacc_y", "angacc_z")


def geometric_stiffness(rom: ROM) -> np.ndarray:
    """The ROM's K̂_G (ncases, m, m), the UNSTIFFENED_CASES' zero; (0, m, m) without geometric
    stiffening."""
    gs = rom.geometric_stiffness
    m = rom.n_modes
    if not gs:
        return np.zeros((0, m, m))
    K_G = np.array(gs["K_G"], float).reshape(-1, m, m)
    for c, name in enumerate(gs["cases"]):
        if name in UNSTIFFENED_CASES:
            K_G[c] = 0.0
    return K_G
