"""Planar scenes (motion in the x–y plane): per body the seed's x, y, θ plus modal coordinates.

A point: r = R + A(θ) ū, ū = x̄ + Φ q (x, y rows), Ȧ = A J θ̇ with J = [[0, −1], [1, 0]].
From r̈ = R̈ + A(J ū θ̈ − ū θ̇² + 2 J Φq̇ θ̇ + Φ q̈) and ∫ρ δrᵀ r̈ dV, with the in-plane invariants
(S = s0 + I3 q, B_kl = P1[k,l] + qᵀP2[k,l], k, l ∈ {x, y}):
  M = [[m I, A J S, A I3], [·, P_xx + P_yy, B_xy − B_yx], [·, ·, P2[x,x] + P2[y,y]]]
  Q_v,R = A(−θ̇² S + 2θ̇ J I3 q̇),   Q_v,θ = 2θ̇ (B_xx + B_yy)·q̇,
  Q_v,q = −θ̇² (B_xx + B_yy) + 2θ̇ (P2[y,x] − P2[x,y]) q̇.
Only the modes that move in the plane are kept (`in_plane_modes`). The terms, markers and
joints are evaluated by kernels.body2_terms (∂Q_v/∂ẋ: body2_velocity_tangent), _marker2_point
and _joints2.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as la

from contracts.joint_kinds import KINDS, conditions, rows
from contracts.rom import ROM

from . import kernels
from .flexible_body import geometric_stiffness
from .markers import Marker
from .system import System


def in_plane_modes(rom: ROM, threshold: float = 0.5) -> ROM:
    """The ROM restricted to the modes that live in the x–y plane.

    The in-plane share of the modal mass, M_p v = μ M v (M_p = P2[x,x] + P2[y,y]), separates
    in-plane (μ → 1) from out-of-plane (μ → 0) motion even for degenerate pairs (square bars);
    the kept subspace is then re-diagonalised (Rayleigh–Ritz) so that reduced M = I, K = Ω²."""
    m = rom.n_modes
    if m == 0:
        return rom
    P2 = rom.invariants["P2"]
    Mp = P2[0, 0] + P2[1, 1]
    Mfull = Mp + P2[2, 2]
    mu, V = la.eigh(0.5 * (Mp + Mp.T), 0.5 * (Mfull + Mfull.T))
    V = V[:, mu > threshold]
    if V.shape[1] == 0:
        return _with_modes(rom, np.zeros((m, 0)))
    Kr, Mr = V.T @ rom.K @ V, V.T @ Mfull @ V
    lam, W = la.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
    return _with_modes(rom, V @ W)


def _with_modes(rom: ROM, T: np.ndarray) -> ROM:
    """The ROM in new modal coordinates q = T q' (every invariant transforms linearly)."""
    inv = rom.invariants
    new_inv = {"mass": inv["mass"], "s0": inv["s0"], "P0": inv["P0"], "I3": inv["I3"] @ T,
               "P1": inv["P1"] @ T, "P2": np.einsum("ia,klij,jb->klab", T, inv["P2"], T)}
    K, D = T.T @ rom.K @ T, T.T @ rom.D @ T
    M = new_inv["P2"][0, 0] + new_inv["P2"][1, 1] + new_inv["P2"][2, 2]
    itf = {k: {**v, "Phi_t": v["Phi_t"] @ T, "Phi_r": v["Phi_r"] @ T} for k, v in rom.interfaces.items()}
    freq = np.sqrt(np.clip(np.diag(K), 0, None)) / (2 * np.pi)
    stress = None if rom.stress_modes is None else np.einsum("jns,ja->ans", rom.stress_modes, T)
    gs = rom.geometric_stiffness
    if gs:
        gs = {"cases": gs["cases"], "K_G": np.einsum("ia,cij,jb->cab", T, gs["K_G"], T)}
    section = rom.section and {**rom.section, "strains": np.einsum("jnk,ja->ank", rom.section["strains"], T)}
    return replace(rom, modes=rom.modes @ T, K=K, M=M, D=D, invariants=new_inv, interfaces=itf,
                   frequencies_hz=freq, stress_modes=stress, geometric_stiffness=gs, section=section)


class PlanarBody:
    planar = True

    def __init__(self, rom: ROM):
        inv = rom.invariants
        self.rom, self.name = rom, rom.name
        self.mass = float(inv["mass"])
        self.m = m = rom.n_modes
        self.K = np.asarray(rom.K, float).reshape(m, m)
        self.D = np.asarray(rom.D, float).reshape(m, m)
        self.K_G = geometric_stiffness(rom)
        self.record = kernels.pack_body(self.mass, inv["s0"], inv["P0"], inv["I3"], inv["P1"], inv["P2"], self.K,
                                        self.D, self.planar, self.K_G)


@dataclass
class PlanarState:
    R: np.ndarray          # (2,)
    theta: float
    q: np.ndarray
    A: np.ndarray          # (2, 2)


class PlanarMarker(Marker):
    """A Marker in the plane: x (2,), Phi_t (2, m), and Phi_r the in-plane rotation row (m,)."""

    def angle(self, st):
        if self.body is None:
            return 0.0
        b = st[self.body]
        return b.theta + self.Phi_r @ b.q


class PlanarJoint:
    """revolute: r1 = r2 (2); prismatic: (r2 − r1)·n1 = 0 and θ2 − θ1 = θ0 (2);
    fixed: r1 = r2 and θ2 − θ1 = θ0 (3); a drive adds θ_d(t) to the angle condition (a revolute
    joint gets one: 3). Rows and Jacobians: kernels/joints.py _joints2."""

    def __init__(self, name, kind, m1: PlanarMarker, m2: PlanarMarker, axis_local1, theta0, drive=None):
        self.name, self.kind, self.m1, self.m2 = name, kind, m1, m2
        self.axis1, self.theta0, self.drive = axis_local1, theta0, drive
        self.slides, self.conditions = KINDS[kind].slides, conditions(kind, True)
        self.n = rows(kind, True, drive is not None)

    def record(self) -> np.ndarray:
        axis = np.zeros(2) if self.axis1 is None else np.asarray(self.axis1, float)
        return np.concatenate([axis, [float(self.theta0)]])


class PlanarSystem(System):
    """Same interface as System (multibody/system.py) for the integrators."""

    n_rigid = 3                                     # x, y, θ per body, then its modal coordinates

    def __init__(self, bodies: list[PlanarBody], joints: list, gravity, names: list[str], loads=()):
        super().__init__(bodies, joints, np.asarray(gravity, float)[:2], names, loads)

    def _init_constraints(self):
        self.n_normalization = 0
        self.n_constraints = sum(j.n for j in self.joints)

    def state(self, x):
        out = []
        x = np.ascontiguousarray(x, dtype=float)
        for i in range(len(self.bodies)):
            xi = x[self.slices(i)]
            out.append(PlanarState(xi[:2], float(xi[2]), xi[3:], kernels.rot2(xi[2])))
        return out

    def body_velocities(self, x, xd):
        """v = [Ṙ, θ̇, q̇] per body (the coordinates' own rates)."""
        return [xd[self.slices(i)] for i in range(len(self.bodies))]

    def normalization_gamma(self, xd):
        return np.zeros(0)

    def frames(self, x):
        """(R, A) per body in 3-D for output: the plane is z = 0."""
        out = []
        for s in self.state(x):
            A = np.eye(3)
            A[:2, :2] = s.A
            out.append((np.array([s.R[0], s.R[1], 0.0]), A))
        return out

    def momentum(self, x, xd):
        raise NotImplementedError("momentum of planar systems")
