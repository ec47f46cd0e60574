"""Explicit integration for non-stiff scenes: classical Runge–Kutta 4 on the index-1 form

  [[M, Φ_xᵀ], [Φ_x, 0]] [ẍ; λ] = [f; γ],   γ = −(d/dτ)(Φ_x ẋ + Φ_t) along the motion,

followed by a projection of positions and velocities back onto Φ = 0 and Φ_x ẋ + Φ_t = 0
(coordinate projection, Hairer–Wanner VII.2), so constraint drift cannot grow. Stable for
h ω_max < 2.8: the highest modal frequency sets the step.

With geometric stiffening the index-1 system is solved by fixed-point passes
(generalized_alpha.index1_solve, shared with the consistent initial state).
"""
from __future__ import annotations

import numpy as np

from contracts.errors import SimulationError

from .generalized_alpha import Step, index1_solve


def constraint_rate(system, x, xd, t, eps=1e-6):
    """Φ_x ẋ + Φ_t (the velocity constraint), with Φ_t by central differences."""
    phi, J = system.constraints(x, t)
    phi_t = (system.constraints(x, t + eps, False)[0] - system.constraints(x, t - eps, False)[0]) / (2 * eps)
    return J @ xd + phi_t, J


def accelerations(system, x, xd, t, eps=1e-5):
    """ẍ and λ of the index-1 system; γ by a central difference of the velocity constraint
    along (ẋ, 1), except the normalisation rows (|p|² − 1), whose γ is exact."""
    M, f = system.mass_and_forces(x, xd, t)
    _, J = system.constraints(x, t)
    nj = system.n_constraints - system.n_normalization
    gamma = np.zeros(system.n_constraints)
    if nj:
        up = constraint_rate(system, x + eps * xd, xd, t + eps)[0]
        dn = constraint_rate(system, x - eps * xd, xd, t - eps)[0]
        gamma[:nj] = -(up[:nj] - dn[:nj]) / (2 * eps)
    gamma[nj:] = system.normalization_gamma(xd)
    return index1_solve(system, x, xd, t, M, f, J, gamma)


def highest_frequency(system, x, t, eps=1e-7):
    """ω_max (rad/s) of the motion linearised at rest at x on the constraints: (Nᵀ K_t N, Nᵀ M N)
    with N a basis of ker Φ_x and K_t = −∂f/∂x by central differences."""
    n = system.n
    M, _ = system.mass_and_forces(x, np.zeros(n), t)
    _, J = system.constraints(x, t)
    K = np.empty((n, n))
    for i in range(n):
        d = eps * max(1.0, abs(x[i]))
        up, dn = x.copy(), x.copy()
        up[i] += d
        dn[i] -= d
        K[:, i] = -(system.mass_and_forces(up, np.zeros(n), t)[1] - system.mass_and_forces(dn, np.zeros(n), t)[1]) / (2 * d)
    _, sv, Vt = np.linalg.svd(J) if J.size else (None, np.zeros(0), np.eye(n))
    N = Vt[int(np.sum(sv > 1e-10 * max(1.0, sv.max(initial=0.0)))):].T
    lam = np.linalg.eigvals(np.linalg.solve(N.T @ M @ N, N.T @ K @ N))
    return float(np.sqrt(np.max(np.abs(lam), initial=0.0)))


def project(system, x, xd, t, tol=1e-13, max_iter=10):
    """Closest point on Φ = 0 (Gauss–Newton, minimum-norm steps), then velocities onto the
    velocity constraint."""
    for _ in range(max_iter):
        phi, J = system.constraints(x, t)
        if np.max(np.abs(phi), initial=0.0) < tol:
            break
        x = x - J.T @ np.linalg.solve(J @ J.T, phi)
    c, J = constraint_rate(system, x, xd, t)
    xd = xd - J.T @ np.linalg.solve(J @ J.T, c)
    return x, xd


class RungeKutta4:
    def __init__(self, system, h: float, hint=None):
        self.sys, self.h = system, h
        self.hint = hint or (lambda: "")

    def step(self, s: Step) -> Step:
        sys_, h, t = self.sys, self.h, s.t

        def F(x, v, tt):
            return v, accelerations(sys_, x, v, tt)[0]

        k1 = F(s.x, s.xd, t)
        k2 = F(s.x + 0.5 * h * k1[0], s.xd + 0.5 * h * k1[1], t + 0.5 * h)
        k3 = F(s.x + 0.5 * h * k2[0], s.xd + 0.5 * h * k2[1], t + 0.5 * h)
        k4 = F(s.x + h * k3[0], s.xd + h * k3[1], t + h)
        x = s.x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        xd = s.xd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(xd))):
            raise SimulationError(f"the explicit step blew up at t = {t + h:.6g} s{self.hint()}")
        x, xd = project(sys_, x, xd, t + h)
        xdd, lam = accelerations(sys_, x, xd, t + h)
        return Step(t + h, x, xd, xdd, xdd, lam, 4)

    def advance(self, s: Step, k: int, T, X, V, L) -> Step:
        """k steps from s, the times and states after each into rows 0..k−1 of T, X, V, L."""
        t0 = s.t
        for i in range(k):
            s.t = t0 + i * self.h                     # not summed step by step: no drift over a chunk
            s = self.step(s)
            T[i], X[i], V[i], L[i] = s.t, s.x, s.xd, s.lam
        return s
