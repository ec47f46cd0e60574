"""Index-3 generalised-α for M(x) ẍ + Φ_xᵀ λ = f(x, ẋ, t), Φ(x, t) = 0
(Arnold & Brüls, Multibody Syst Dyn 18 (2007), Algorithm 1, with the scaling of their
section 4: dynamic rows divided by β', multipliers by β').

  (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ẍ_{n+1} + α_f ẍ_n
  x_{n+1} = x_n + h ẋ_n + h² (½ − β) a_n + h² β a_{n+1},   ẋ_{n+1} = ẋ_n + h (1 − γ) a_n + h γ a_{n+1}
  α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = ½ + α_f − α_m, β = ¼ (γ + ½)²   (Chung–Hulbert)
Newton on (x_{n+1}, λ) with ẋ and ẍ slaved to x: Δẋ = γ' Δx, Δẍ = β' Δx,
β' = (1 − α_m)/(h² β (1 − α_f)), γ' = γ/(h β). The tangent is a finite-difference Jacobian of
the residual, reused over steps and refreshed when Newton slows (modified Newton).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la


class SimulationError(RuntimeError):
    """A run that cannot go on; the message names the time, the residual and a likely cause."""


def alpha_parameters(rho_inf: float):
    am = (2 * rho_inf - 1) / (rho_inf + 1)
    af = rho_inf / (rho_inf + 1)
    gamma = 0.5 + af - am
    beta = 0.25 * (gamma + 0.5) ** 2
    return am, af, gamma, beta


@dataclass
class Step:
    t: float
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    a: np.ndarray
    lam: np.ndarray
    iterations: int = 0


class GeneralizedAlpha:
    def __init__(self, system, h: float, rho_inf: float = 0.9, tol: float = 1e-10, max_iter: int = 20,
                 hint=None):
        self.sys, self.h, self.tol, self.max_iter = system, h, tol, max_iter
        self.am, self.af, self.gamma, self.beta = alpha_parameters(rho_inf)
        self.bp = (1 - self.am) / (h * h * self.beta * (1 - self.af))
        self.gp = self.gamma / (h * self.beta)
        self.hint = hint or (lambda: "")
        self._S = None                   # factorised iteration matrix (reused)

    # --- residual and its Jacobian ---------------------------------------------------------------

    def residual(self, x, xd, xdd, lam, t):
        M, f = self.sys.mass_and_forces(x, xd, t)
        phi, J = self.sys.constraints(x, t)
        return M @ xdd - f + J.T @ lam, phi, M, J

    def iteration_matrix(self, x, xd, xdd, lam, t, M, J):
        """[[M + (γ'/β') C_t + K_t/β', Φ_xᵀ], [Φ_x, 0]] with K_t, C_t by central differences."""
        n = self.sys.n
        Kt, Ct = np.zeros((n, n)), np.zeros((n, n))
        for i in range(n):
            e = np.zeros(n)
            dx = 1e-7 * max(1.0, abs(x[i]))
            e[i] = dx
            Kt[:, i] = (self.residual(x + e, xd, xdd, lam, t)[0] - self.residual(x - e, xd, xdd, lam, t)[0]) / (2 * dx)
            dv = 1e-7 * max(1.0, abs(xd[i]))
            e[i] = dv
            Ct[:, i] = (self.residual(x, xd + e, xdd, lam, t)[0] - self.residual(x, xd - e, xdd, lam, t)[0]) / (2 * dv)
        S = np.block([[M + (self.gp / self.bp) * Ct + Kt / self.bp, J.T], [J, np.zeros((len(J), len(J)))]])
        return la.lu_factor(S)

    # --- one step --------------------------------------------------------------------------------

    def step(self, s: Step) -> Step:
        h, am, af, gamma, beta = self.h, self.am, self.af, self.gamma, self.beta
        t = s.t + h
        xdd = np.zeros_like(s.x)
        a = (af * s.xdd - am * s.a) / (1 - am)
        xd = s.xd + h * (1 - gamma) * s.a + h * gamma * a
        x = s.x + h * s.xd + h * h * (0.5 - beta) * s.a + h * h * beta * a
        lam = s.lam.copy()
        n = self.sys.n
        for attempt in range(2):
            xi, xdi, xddi, lami = x.copy(), xd.copy(), xdd.copy(), lam.copy()
            for it in range(1, self.max_iter + 1):
                r, phi, M, J = self.residual(xi, xdi, xddi, lami, t)
                if not (np.all(np.isfinite(r)) and np.all(np.isfinite(phi))):
                    break
                if self._S is None:
                    self._S = self.iteration_matrix(xi, xdi, xddi, lami, t, M, J)
                d = la.lu_solve(self._S, -np.concatenate([r / self.bp, phi]))
                dx = d[:n]
                xi += dx
                xdi += self.gp * dx
                xddi += self.bp * dx
                lami += self.bp * d[n:]
                if np.max(np.abs(dx)) <= self.tol * max(1.0, np.max(np.abs(xi))):
                    phi = self.sys.constraints(xi, t, with_jacobian=False)[0]
                    if np.max(np.abs(phi)) <= max(self.tol, 1e-12):
                        if it > 6:
                            self._S = None      # converging slowly: a fresh tangent next step
                        return Step(t, xi, xdi, xddi, a + (1 - af) / (1 - am) * xddi, lami, it)
            self._S = None                      # retry once from the predictor with a fresh tangent
        res = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else float("nan")
        raise SimulationError(f"Newton did not converge at t = {t:.6g} s (residual {res:.3g}, "
                              f"{self.max_iter} iterations){self.hint()}")


def consistent_initial_state(system, x0, xd0, t0: float, tol: float = 1e-12) -> Step:
    """Project positions and velocities onto the constraints and solve for ẍ and λ.

    Positions: min |x − x0|² with Φ(x) = 0 (Gauss–Newton); velocities: min (ẋ − ẋ0)ᵀM(ẋ − ẋ0)
    with Φ_x ẋ + Φ_t = 0; accelerations: [M Φ_xᵀ; Φ_x 0][ẍ; λ] = [f; −(d²/dτ²)Φ(x + τẋ, t + τ)]."""
    x = np.array(x0, float)
    nc = system.n_constraints
    for _ in range(50):
        phi, J = system.constraints(x, t0)
        if np.max(np.abs(phi), initial=0.0) < tol:
            break
        dx = -J.T @ np.linalg.lstsq(J @ J.T, phi, rcond=None)[0]
        x += dx
    else:
        raise SimulationError(f"the initial positions cannot be made consistent with the joints "
                              f"(residual {np.max(np.abs(phi)):.3g} m); check joint locations")
    phi, J = system.constraints(x, t0)
    M, _ = system.mass_and_forces(x, xd0, t0)
    eps = 1e-6
    phi_t = (system.constraints(x, t0 + eps, False)[0] - system.constraints(x, t0 - eps, False)[0]) / (2 * eps)
    Z = np.zeros((nc, nc))
    A = np.block([[M, J.T], [J, Z]])
    _check_rank(A, system, x, t0)
    xd = np.linalg.solve(A, np.concatenate([M @ xd0, -phi_t]))[:system.n]
    M, f = system.mass_and_forces(x, xd, t0)
    tau = 1e-4
    c = [system.constraints(x + s * tau * xd, t0 + s * tau, False)[0] for s in (-1, 0, 1)]
    gamma = -(c[0] - 2 * c[1] + c[2]) / tau**2
    sol = np.linalg.solve(np.block([[M, J.T], [J, Z]]), np.concatenate([f, gamma]))
    xdd, lam = sol[:system.n], sol[system.n:]
    return Step(t0, x, xd, xdd, xdd.copy(), lam)


def _check_rank(A, system, x, t):
    """A singular augmented matrix means redundant joints: name the first joint whose rows are
    dependent on the joints before it (and the |p| = 1 rows)."""
    s = np.linalg.svd(A, compute_uv=False)
    if s[-1] >= 1e-12 * s[0]:
        return
    _, J = system.constraints(x, t)
    rows = [J[system.n_constraints - system.n_normalization:]]
    start = 0
    for joint in system.joints:
        block = J[start:start + joint.n]
        start += joint.n
        stacked = np.vstack(rows + [block])
        if np.linalg.matrix_rank(stacked, tol=1e-10 * max(1.0, np.abs(stacked).max())) < len(stacked):
            raise SimulationError(f"joint '{joint.name}' is redundant with the joints before it (singular "
                                  "constraint Jacobian): remove it or replace it by a joint with fewer conditions")
        rows.append(block)
    raise SimulationError("the system matrix is singular: a body has a direction that no mass, joint or "
                          "force determines")
