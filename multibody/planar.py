"""Planar scenes (motion in the x–y plane): per body the seed's x, y, θ plus modal coordinates.

A point: r = R + A(θ) ū, ū = x̄ + Φ q (x, y rows), Ȧ = A J θ̇ with J = [[0, −1], [1, 0]].
From r̈ = R̈ + A(J ū θ̈ − ū θ̇² + 2 J Φq̇ θ̇ + Φ q̈) and ∫ρ δrᵀ r̈ dV, with the in-plane invariants
(S = s0 + I3 q, B_kl = P1[k,l] + qᵀP2[k,l], k, l ∈ {x, y}):
  M = [[m I, A J S, A I3], [·, P_xx + P_yy, B_xy − B_yx], [·, ·, P2[x,x] + P2[y,y]]]
  Q_v,R = A(−θ̇² S + 2θ̇ J I3 q̇),   Q_v,θ = 2θ̇ (B_xx + B_yy)·q̇,
  Q_v,q = −θ̇² (B_xx + B_yy) + 2θ̇ (P2[y,x] − P2[x,y]) q̇.
Only the modes that move in the plane are kept (`in_plane_modes`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as la

from ffrf.rom import ROM

J2 = np.array([[0.0, -1.0], [1.0, 0.0]])


def rot2(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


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
    return replace(rom, modes=rom.modes @ T, K=K, M=M, D=D, invariants=new_inv, interfaces=itf,
                   frequencies_hz=freq, stress_modes=stress)


class PlanarBody:
    def __init__(self, rom: ROM):
        inv = rom.invariants
        self.rom, self.name = rom, rom.name
        self.mass = float(inv["mass"])
        self.s0 = np.asarray(inv["s0"], float)[:2]
        self.m = rom.n_modes
        m = self.m
        self.I3 = np.asarray(inv["I3"], float).reshape(3, m)[:2]
        self.P0 = np.asarray(inv["P0"], float)[:2, :2]
        self.P1 = np.asarray(inv["P1"], float).reshape(3, 3, m)[:2, :2]
        self.P2 = np.asarray(inv["P2"], float).reshape(3, 3, m, m)[:2, :2]
        self.M_qq = self.P2[0, 0] + self.P2[1, 1]
        self.W = self.P2[1, 0] - self.P2[0, 1]
        self.K = np.asarray(rom.K, float).reshape(m, m)
        self.D = np.asarray(rom.D, float).reshape(m, m)

    def first_moment(self, q):
        return self.s0 + self.I3 @ q

    def B(self, q):
        return self.P1 + np.einsum("klij,i->klj", self.P2, q)

    def mass_matrix(self, A, q):
        m = self.m
        B = self.B(q)
        S = self.first_moment(q)
        P = self.P0 + np.einsum("klj,j->kl", B, q) + np.einsum("lkj,j->kl", self.P1, q)
        M = np.zeros((3 + m, 3 + m))
        M[:2, :2] = self.mass * np.eye(2)
        M[:2, 2] = A @ J2 @ S
        M[2, 2] = P[0, 0] + P[1, 1]
        if m:
            M[:2, 3:] = A @ self.I3
            M[2, 3:] = B[0, 1] - B[1, 0]
            M[3:, 3:] = self.M_qq
        M[2:, :2] = M[:2, 2:].T
        M[3:, 2] = M[2, 3:]
        return M

    def forces(self, A, q, thd, qd, g):
        """Gravity − Q_v − (K q + D q̇) in (R, θ, q)."""
        m = self.m
        S = self.first_moment(q)
        B = self.B(q)
        f = np.zeros(3 + m)
        f[:2] = self.mass * g - A @ (-thd * thd * S + 2 * thd * (J2 @ (self.I3 @ qd)))
        f[2] = (A @ J2 @ S) @ g
        if m:
            trB = B[0, 0] + B[1, 1]
            f[2] -= 2 * thd * trB @ qd
            f[3:] = self.I3.T @ (A.T @ g) + thd * thd * trB - 2 * thd * (self.W @ qd) - self.K @ q - self.D @ qd
        return f

    def energies(self, R, A, q, v, g):
        kin = 0.5 * v @ self.mass_matrix(A, q) @ v
        pot = -g @ (self.mass * R + A @ self.first_moment(q))
        return kin, pot, 0.5 * q @ self.K @ q


@dataclass
class PlanarState:
    R: np.ndarray          # (2,)
    theta: float
    q: np.ndarray
    A: np.ndarray          # (2, 2)


@dataclass
class PlanarMarker:
    body: int | None
    x: np.ndarray          # (2,) body frame (world for ground)
    Phi_t: np.ndarray      # (2, m)
    phi_r: np.ndarray      # (m,) in-plane elastic rotation row
    label: str = ""

    def position(self, st):
        if self.body is None:
            return self.x
        b = st[self.body]
        return b.R + b.A @ (self.x + self.Phi_t @ b.q)

    def position_jacobian(self, st):
        b = st[self.body]
        u = self.x + self.Phi_t @ b.q
        return np.column_stack([np.eye(2), b.A @ J2 @ u, b.A @ self.Phi_t])

    def angle(self, st):
        if self.body is None:
            return 0.0
        b = st[self.body]
        return b.theta + self.phi_r @ b.q

    def angle_jacobian(self, st):
        return np.concatenate([[0.0, 0.0, 1.0], self.phi_r])


class PlanarJoint:
    """revolute: r1 = r2 (2); prismatic: (r2 − r1)·n1 = 0 and θ2 − θ1 = θ0 (2);
    fixed: r1 = r2 and θ2 − θ1 = θ0 (3); a drive on a revolute adds θ2 − θ1 − θ0 = θ_d(t)."""

    def __init__(self, name, kind, m1: PlanarMarker, m2: PlanarMarker, axis_local1, theta0, drive=None):
        self.name, self.kind, self.m1, self.m2 = name, kind, m1, m2
        self.axis1, self.theta0, self.drive = axis_local1, theta0, drive
        self.n = {"revolute": 2, "prismatic": 2, "fixed": 3}[kind] + (1 if drive is not None else 0)

    def evaluate(self, st, t, with_jacobian=True):
        m1, m2 = self.m1, self.m2
        rows, terms = [], []
        r1, r2 = m1.position(st), m2.position(st)
        if self.kind in ("revolute", "fixed"):
            rows.append(r1 - r2)
            terms.append([(m1, np.eye(2), "r"), (m2, -np.eye(2), "r")])
        if self.kind == "prismatic":             # r2 − r1 stays along the axis turning with marker 1
            n1 = rot2(m1.angle(st)) @ (J2 @ self.axis1)
            d = r2 - r1
            rows.append(np.array([d @ n1]))
            terms.append([(m1, -n1[None], "r"), (m2, n1[None], "r"), (m1, np.array([[d @ (J2 @ n1)]]), "a")])
        if self.kind in ("prismatic", "fixed") or self.drive is not None:
            target = self.theta0 + (self.drive(t) if self.drive is not None else 0.0)
            rows.append(np.array([m2.angle(st) - m1.angle(st) - target]))
            terms.append([(m1, -np.ones((1, 1)), "a"), (m2, np.ones((1, 1)), "a")])
        phi = np.concatenate(rows)
        if not with_jacobian:
            return phi, None
        out, row = {}, 0
        for r, term in zip(rows, terms):
            k = len(r)
            for marker, coef, kind in term:
                if marker.body is None:
                    continue
                Jm = marker.position_jacobian(st) if kind == "r" else marker.angle_jacobian(st)[None]
                B = out.setdefault(marker.body, np.zeros((self.n, Jm.shape[1])))
                B[row:row + k] += coef @ Jm
            row += k
        return phi, out


class PlanarSystem:
    """Same interface as System (multibody/system.py) for the integrators."""

    def __init__(self, bodies: list[PlanarBody], joints: list, gravity, names: list[str]):
        self.bodies, self.joints, self.names = bodies, joints, names
        self.g = np.asarray(gravity, float)[:2]
        sizes = [3 + b.m for b in bodies]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n = int(self.offsets[-1])
        self.n_normalization = 0
        self.n_constraints = sum(j.n for j in joints)

    def slices(self, i):
        return slice(self.offsets[i], self.offsets[i + 1])

    def state(self, x):
        out = []
        for i in range(len(self.bodies)):
            xi = x[self.slices(i)]
            out.append(PlanarState(xi[:2], float(xi[2]), xi[3:], rot2(xi[2])))
        return out

    def mass_and_forces(self, x, xd, t):
        M = np.zeros((self.n, self.n))
        f = np.zeros(self.n)
        for i, (b, s) in enumerate(zip(self.bodies, self.state(x))):
            sl = self.slices(i)
            v = xd[sl]
            M[sl, sl] = b.mass_matrix(s.A, s.q)
            f[sl] = b.forces(s.A, s.q, v[2], v[3:], self.g)
        return M, f

    def constraints(self, x, t, with_jacobian=True):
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
        return phi, J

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

    def energies(self, x, xd):
        tot = np.zeros(3)
        for i, (b, s) in enumerate(zip(self.bodies, self.state(x))):
            tot += b.energies(s.R, s.A, s.q, xd[self.slices(i)], self.g)
        return tuple(tot)
