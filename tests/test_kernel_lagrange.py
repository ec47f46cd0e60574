"""The compiled body terms (multibody/kernels/, through System and PlanarSystem) against an
independent reference: bodies made of point masses, and Lagrange's equations for them.

A reference body is N point masses m_i at body-frame points x̄_i with mode shapes Φ_i (3 × m)
and a modal stiffness K (damping D). A particle sits at r_i = R + A (x̄_i + Φ_i q), so
  T(x, ẋ) = ½ Σ m_i |ṙ_i|²,   V(x) = −Σ m_i g·r_i + ½ qᵀ K q,
and Lagrange's equations d/dt ∂T/∂ẋ − ∂T/∂x + ∂V/∂x + [0; D q̇] = 0, with
d/dt ∂T/∂ẋ = M ẍ + Ṁ ẋ, give the right-hand side of M ẍ = f:
  f = −(Ṁ ẋ − ∂T/∂x) − ∂V/∂x − [0; D q̇].
Here r_i is evaluated from the particles with a rotation matrix written in this file; ṙ_i and
∂r_i/∂x by complex-step differentiation (exact to rounding); ∂T/∂x, ∂V/∂x and Ṁ ẋ by central
differences. The kernels instead get the ROM invariants (sums over the particles: mass, s0, I3,
P0, P1, P2 as docs/rom-format.md defines them) and evaluate the closed forms of docs/theory.md
section 4 (M(q), Q_v, Q_g). Nothing of the kernels' formulas is used by the reference, so
agreement checks the mass matrix, the quadratic velocity vector, gravity, elastic and damping
forces, the energies and the packing of the invariants (and, planar, in_plane_modes).

Checked at random states (fixed seeds), one and two bodies, 3-D (x = [R, p, q], Euler
parameters) and planar (x = [x, y, θ, q]):
  mass matrix M(x) = ∂²T/∂ẋ², kinetic, gravity and elastic energies, and f of Lagrange's
  equations without gravity, with gravity, and with gravity and modal damping.
"""
from dataclasses import dataclass
from functools import cache

import numpy as np
import pytest
import scipy.linalg as la

from contracts.rom import ROM, check_rom
from multibody.flexible_body import FlexibleBody
from multibody.planar import PlanarBody, PlanarSystem, in_plane_modes
from multibody.system import System

GRAVITY = np.array([1.3, -9.81, 2.1])       # off the axes; planar systems use its x, y
CS = 1e-30                                  # complex step: Im f(x + i h v)/h = f'(x) v to rounding
H = 1e-6                                    # central-difference step (x and ẋ are O(1))
CASES = [("3d", 1), ("3d", 2), ("planar", 1), ("planar", 2)]
FORCES = ["no gravity", "gravity", "gravity and damping"]
STATES = range(3)

# Tolerances. The mass matrix and the energies are exact on both sides (sums of products of
# O(1) numbers; the complex step has no truncation or cancellation), so they agree to rounding:
# observed ≲ 1e-15 relative, so 1e-12 leaves a 1000x margin.
TOL_EXACT = 1e-12
# Lagrange's f takes central differences with step h = 1e-6 of T, V (|T|, |V| ≲ 1e2 J) and M:
# truncation O(h² |T'''|) ~ 1e-12 relative, round-off O(ε |T| / h) ~ 2e-16 · 1e2 / 1e-6 = 2e-8
# absolute, ~1e-10 relative to the largest term (|Ṁẋ|, |∂T/∂x|, |∂V/∂x|, |Dq̇|: 10…300 at these
# states). Observed ≲ 5e-10, so 1e-7 leaves a 200x margin, while a wrong sign or a missing
# velocity term (≳ 1 N, ≳ 1e-3 of the scale) would exceed it 1e4 times.
TOL_LAGRANGE = 1e-7


# ---------------------------------------------------------------- the particle bodies

@dataclass
class ParticleBody:
    masses: np.ndarray      # (N,)
    xbar: np.ndarray        # (N, 3) body frame
    Phi: np.ndarray         # (N, 3, m): particle i moves by Phi[i] @ q
    K: np.ndarray           # (m, m)
    D: np.ndarray           # (m, m)

    @property
    def m(self):
        return self.Phi.shape[2]


def particle_body(rng, m, damped, planar, n=8):
    """Random masses, positions and modes; SPD K (and D). Planar: m in-plane modes (Φ_z = 0) and
    one out-of-plane mode (only z) that in_plane_modes must drop."""
    masses = rng.uniform(0.5, 1.5, n)
    xbar = rng.uniform(-0.4, 0.4, (n, 3)) + np.array([0.2, -0.1, 0.05])   # origin off the COM
    Phi = 0.1 * rng.normal(size=(n, 3, m + planar))
    if planar:
        Phi[:, 2, :m] = 0.0
        Phi[:, :2, m] = 0.0
    k = Phi.shape[2]
    B = rng.normal(size=(k, k))
    K = 20.0 * (B @ B.T / k + np.eye(k))
    C = rng.normal(size=(k, k))
    D = 2.0 * (C @ C.T / k + np.eye(k)) if damped else np.zeros((k, k))
    return ParticleBody(masses, xbar, Phi, K, D)


def particle_rom(b: ParticleBody, name: str) -> ROM:
    """The ROM of a particle body: its invariants are sums over the particles (docs/rom-format.md:
    P1[k,l] = X_kᵀ M_s Φ_l, P2[k,l] = Φ_kᵀ M_s Φ_l with M_s = diag(m_i), Φ_k = modes[k::3])."""
    mi, X, Phi = b.masses, b.xbar, b.Phi
    mass = mi.sum()
    inv = {"mass": mass,
           "s0": np.einsum("i,ik->k", mi, X),
           "I3": np.einsum("i,ika->ka", mi, Phi),
           "P0": np.einsum("i,ik,il->kl", mi, X, X),
           "P1": np.einsum("i,ik,ila->kla", mi, X, Phi),
           "P2": np.einsum("i,ika,ilb->klab", mi, Phi, Phi)}
    Mqq = np.einsum("i,ika,ikb->ab", mi, Phi, Phi)
    c = inv["s0"] / mass
    Pc = inv["P0"] - mass * np.outer(c, c)
    freq = np.sqrt(la.eigh(b.K, Mqq, eigvals_only=True)) / (2 * np.pi)
    rom = ROM(name=name, input_hash="", method="modes",
              frame={"origin_in_geometry": np.zeros(3), "axes": "geometry", "description": "particles",
                     "reference_conditions": {}},
              order=0, nodes=X.copy(), cells=np.zeros((0, 4), dtype=np.int64),
              modes=Phi.reshape(3 * len(mi), b.m), frequencies_hz=freq, K=b.K, M=Mqq, D=b.D,
              invariants=inv, interfaces={}, stress_modes=None,
              mass_properties={"mass": mass, "center_of_mass": c, "inertia": np.trace(Pc) * np.eye(3) - Pc})
    return check_rom(rom)


def in_plane(b: ParticleBody, rom: ROM):
    """in_plane_modes(rom) and the particle body in its modal coordinates q = T q'
    (T from the modes, Φ' = Φ T, K' = Tᵀ K T, D' = Tᵀ D T), for the planar reference."""
    rom2 = in_plane_modes(rom)
    T = la.lstsq(rom.modes, rom2.modes)[0]
    assert np.allclose(rom.modes @ T, rom2.modes, rtol=0, atol=1e-12)
    assert rom2.n_modes == b.m - 1 and np.abs(T[-1]).max() < 1e-12   # the out-of-plane mode is dropped
    return rom2, ParticleBody(b.masses, b.xbar, b.Phi @ T, T.T @ b.K @ T, T.T @ b.D @ T)


# ---------------------------------------------------------------- the reference

def rotation(p):
    """A of the Euler parameters p/|p| (Shabana sec. 2.6): (e0² − eᵀe) I + 2 e eᵀ + 2 e0 [e]×.
    Normalising makes A(p) a rotation for any p ≠ 0 and ∂A/∂p · p = 0: the direction p moves no
    particle, as in the kernels, where ω̄ = 2Ḡṗ and Ḡp = 0. On |p| = 1 it is the standard formula."""
    e0, e1, e2, e3 = p / np.sqrt(p @ p)      # p @ p, not |p|²: complex steps must stay analytic
    e = np.array([e1, e2, e3])
    skew = np.array([[0, -e3, e2], [e3, 0, -e1], [-e2, e1, 0]])
    return (e0 * e0 - e @ e) * np.eye(3) + 2 * np.outer(e, e) + 2 * e0 * skew


def rotation2(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


class Reference:
    """T, V, M and Lagrange's f of a system of particle bodies, from the particles alone."""

    def __init__(self, bodies, planar, gravity):
        self.bodies, self.planar = bodies, planar
        self.d, self.nr = (2, 3) if planar else (3, 7)
        self.g = np.asarray(gravity, float)[:self.d]
        self.offsets = np.cumsum([0] + [self.nr + b.m for b in bodies])
        self.n = int(self.offsets[-1])
        self.masses = np.concatenate([b.masses for b in bodies])

    def positions(self, x):
        """World positions (N, d) of all particles; x may be complex."""
        out = []
        for b, o in zip(self.bodies, self.offsets):
            if self.planar:
                R, A, q = x[o:o + 2], rotation2(x[o + 2]), x[o + 3:o + 3 + b.m]
            else:
                R, A, q = x[o:o + 3], rotation(x[o + 3:o + 7]), x[o + 7:o + 7 + b.m]
            u = b.xbar[:, :self.d] + b.Phi[:, :self.d] @ q
            out.append(R + u @ A.T)
        return np.concatenate(out)

    def velocities(self, x, xd):
        """ṙ_i = (∂r_i/∂x) ẋ."""
        return self.positions(x + 1j * CS * xd).imag / CS

    def T(self, x, xd):
        v = self.velocities(x, xd)
        return 0.5 * np.einsum("i,ia,ia->", self.masses, v, v)

    def V_gravity(self, x):
        return -self.masses @ (self.positions(x) @ self.g)

    def V_elastic(self, x):
        return sum(0.5 * q @ b.K @ q for b, q in zip(self.bodies, self.modal(x)))

    def V(self, x):
        return self.V_gravity(x) + self.V_elastic(x)

    def modal(self, x):
        return [x[o + self.nr:o + self.nr + b.m] for b, o in zip(self.bodies, self.offsets)]

    def mass_matrix(self, x):
        """∂²T/∂ẋ² = Σ m_i J_iᵀ J_i, J_i = ∂r_i/∂x (T is quadratic in ẋ: exact)."""
        J = np.stack([self.velocities(x, e) for e in np.eye(self.n)], axis=-1)      # (N, d, n)
        return np.einsum("i,iak,ial->kl", self.masses, J, J)

    def lagrange_terms(self, x, xd):
        """Ṁẋ = Σ_k ∂M/∂x_k ẋ_k ẋ (= d/dt M along ẋ), ∂T/∂x, ∂V/∂x and the damping forces."""
        Mdot_xd = (self.mass_matrix(x + H * xd) - self.mass_matrix(x - H * xd)) @ xd / (2 * H)
        dT = np.array([self.T(x + H * e, xd) - self.T(x - H * e, xd) for e in np.eye(self.n)]) / (2 * H)
        dV = np.array([self.V(x + H * e) - self.V(x - H * e) for e in np.eye(self.n)]) / (2 * H)
        damping = np.zeros(self.n)
        for b, o in zip(self.bodies, self.offsets):
            damping[o + self.nr:o + self.nr + b.m] = b.D @ xd[o + self.nr:o + self.nr + b.m]
        return Mdot_xd, dT, dV, damping

    def random_state(self, rng):
        """|p| = 1, pᵀṗ = 0 (|ω̄| = 2|ṗ| of a few rad/s); q, q̇ scaled by the modes' size so that
        the deformation is ~5 % of the body and no force term dominates the others."""
        x, xd = [], []
        for b in self.bodies:
            phi = np.sqrt(np.mean(b.Phi[:, :self.d] ** 2))                # 0.1 for the 3-D bodies
            if self.planar:
                x += [rng.normal(size=2), [rng.uniform(-np.pi, np.pi)]]
                xd += [rng.normal(size=2), [rng.normal(scale=3.0)]]
            else:
                p = rng.normal(size=4)
                p /= np.linalg.norm(p)
                pd = rng.normal(size=4)
                pd -= (pd @ p) * p
                x += [rng.normal(size=3), p]
                xd += [rng.normal(size=3), pd]
            x.append(rng.normal(scale=0.05 / phi, size=b.m))
            xd.append(rng.normal(scale=0.1 / phi, size=b.m))
        return np.concatenate(x), np.concatenate(xd)

    def physical(self, x, xd):
        """Z = diag(I, P, I) per body, P = I − p pᵀ/|p|², and ẍ_p = [0, −|ṗ|² p/|p|², 0].

        Euler parameters carry one redundant direction per body, p itself: the constraint
        |p|² = 1 fixes pᵀp̈ = −|ṗ|², and a force along its gradient 2p in the p rows is absorbed
        by its multiplier. What the motion depends on is therefore only Zᵀ(M ẍ − f) for
        ẍ = Z a + ẍ_p: compare Zᵀ M Z and Zᵀ (f − M ẍ_p). Two correct formulations that
        extend A(p) differently off |p| = 1 (e.g. the unnormalised quadratic A(p)) agree there,
        and an error anywhere else in M or f shows. Planar: nothing is redundant (Z = I)."""
        Z, xdd_p = np.eye(self.n), np.zeros(self.n)
        if not self.planar:
            for o in self.offsets[:-1]:
                p, pd = x[o + 3:o + 7], xd[o + 3:o + 7]
                Z[o + 3:o + 7, o + 3:o + 7] -= np.outer(p, p) / (p @ p)
                xdd_p[o + 3:o + 7] = -(pd @ pd) * p / (p @ p)
        return Z, xdd_p


@cache
def case(kind, n_bodies, forces="gravity"):
    """(kernel system, reference) of n_bodies particle bodies (3 and 2 modes)."""
    planar = kind == "planar"
    rng = np.random.default_rng([n_bodies, int(planar), FORCES.index(forces)])
    gravity = np.zeros(3) if forces == "no gravity" else GRAVITY
    parts, bodies = [], []
    for k, m in enumerate((3, 2)[:n_bodies]):
        b = particle_body(rng, m, forces == "gravity and damping", planar)
        rom = particle_rom(b, f"b{k}")
        if planar:
            rom, b = in_plane(b, rom)
            bodies.append(PlanarBody(rom))
        else:
            bodies.append(FlexibleBody(rom))
        parts.append(b)
    names = [f"b{k}" for k in range(n_bodies)]
    system = (PlanarSystem if planar else System)(bodies, [], gravity, names)
    ref = Reference(parts, planar, gravity)
    assert system.n == ref.n
    return system, ref


def state(ref, kind, n_bodies, k):
    return ref.random_state(np.random.default_rng([7, k, n_bodies, int(kind == "planar")]))


def rel_err(a, b, scale):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / scale


# ---------------------------------------------------------------- tests

@pytest.mark.parametrize("k", STATES)
@pytest.mark.parametrize("kind,n_bodies", CASES)
def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(kind, n_bodies, k):
    system, ref = case(kind, n_bodies)
    x, xd = state(ref, kind, n_bodies, k)
    M = system.mass_and_forces(x, xd, 0.0)[0]
    M_ref = ref.mass_matrix(x)
    Z, _ = ref.physical(x, xd)
    scale = np.abs(M_ref).max()
    assert rel_err(Z @ M @ Z, Z @ M_ref @ Z, scale) < TOL_EXACT     # 3-D: on pᵀṗ = 0 (see Reference.physical)
    assert rel_err(M, M.T, scale) < TOL_EXACT


@pytest.mark.parametrize("k", STATES)
@pytest.mark.parametrize("kind,n_bodies", CASES)
def test_energies_are_those_of_the_particles(kind, n_bodies, k):
    """Kinetic ½ Σ m|ṙ|², gravity −Σ m g·r (no additive constant), elastic ½ qᵀKq."""
    system, ref = case(kind, n_bodies)
    x, xd = state(ref, kind, n_bodies, k)
    kin, pot, ela = system.energies(x, xd)
    T, Vg, U = ref.T(x, xd), ref.V_gravity(x), ref.V_elastic(x)
    scale = abs(T) + abs(Vg) + abs(U)
    assert abs(kin - T) < TOL_EXACT * scale
    assert abs(pot - Vg) < TOL_EXACT * scale
    assert abs(ela - U) < TOL_EXACT * scale


@pytest.mark.parametrize("k", STATES)
@pytest.mark.parametrize("forces", FORCES)
@pytest.mark.parametrize("kind,n_bodies", CASES)
def test_forces_satisfy_lagranges_equations(kind, n_bodies, forces, k):
    """f = −(Ṁẋ − ∂T/∂x) − ∂V/∂x − [0; D q̇], compared as Zᵀ(f − M ẍ_p) (Reference.physical)."""
    system, ref = case(kind, n_bodies, forces)
    x, xd = state(ref, kind, n_bodies, k)
    M, f = system.mass_and_forces(x, xd, 0.0)
    Mdot_xd, dT, dV, damping = ref.lagrange_terms(x, xd)
    f_ref = -(Mdot_xd - dT) - dV - damping
    Z, xdd_p = ref.physical(x, xd)
    scale = max(np.abs(t).max() for t in (Mdot_xd, dT, dV, damping))
    assert rel_err(Z @ (f - M @ xdd_p), Z @ (f_ref - ref.mass_matrix(x) @ xdd_p), scale) < TOL_LAGRANGE
