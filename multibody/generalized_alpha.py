"""Index-3 generalised-α for M(x) ẍ + Φ_xᵀ λ = f(x, ẋ, t), Φ(x, t) = 0
(Arnold & Brüls, Multibody Syst Dyn 18 (2007), Algorithm 1, with the scaling of their
section 4: dynamic rows divided by β', multipliers by β').

  (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ẍ_{n+1} + α_f ẍ_n
  x_{n+1} = x_n + h ẋ_n + h² (½ − β) a_n + h² β a_{n+1},   ẋ_{n+1} = ẋ_n + h (1 − γ) a_n + h γ a_{n+1}
  α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = ½ + α_f − α_m, β = ¼ (γ + ½)²   (Chung–Hulbert)
Newton on (x_{n+1}, λ) with ẋ and ẍ slaved to x: Δẋ = γ' Δx, Δẍ = β' Δx,
β' = (1 − α_m)/(h² β (1 − α_f)), γ' = γ/(h β). The iteration matrix is
  S = [[M + (γ'/β') C_t + K_t/β', Φ_xᵀ], [Φ_x, 0]],   K_t = ∂r/∂x, C_t = ∂r/∂ẋ:
each step starts from its analytic part (K_t → the modal K; C_t → the modal D and the
derivative of the quadratic velocity terms), block-diagonal over the bodies and solved by
blocks and a Schur complement on the constraint rows, band-factorised (kernels/pattern.py,
kernels/band.py: the cost grows with the bodies, not with n²); when Newton slows, the finite-difference
tangent takes over and is reused over steps while it converges fast (modified Newton). Newton
starts from ẍ_{n+1} = ẍ_n. The steps themselves are compiled: kernels.run (through kernels.ga_steps).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contracts.errors import SimulationError

from . import kernels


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
    iterations: int = 0               # Newton residual evaluations (= updates) of the step


# Above this ρ∞ the index-3 method leaves its 2h mode in the constraint directions undamped:
# the kernels then project velocities (kernels.ga_steps), validity.MultiplierGuard watches it.
UNDAMPED_RHO_INF = 0.99


class GeneralizedAlpha:
    def __init__(self, system, h: float, rho_inf: float, tol: float, max_iter: int, hint=None):
        """The scene's solver.rho_inf, .tol (relative Newton tolerance) and .max_iterations."""
        self.sys, self.tol, self.max_iter = system, tol, int(max_iter)
        self.am, self.af, self.gamma, self.beta = alpha_parameters(rho_inf)
        self.hint = hint or (lambda: "")
        n, nc = system.n, system.n_constraints
        self._Sinv = np.zeros((n + nc, n + nc))                  # inverse iteration matrix (kept between steps)
        self._M, self._Jc = np.zeros((n, n)), np.zeros((nc, n))  # the kernel's M and Φ_x (see kernels.run)
        self._state = np.zeros(1, dtype=np.int64)                # 0: analytic tangent, 1: finite differences
        self.project = rho_inf > UNDAMPED_RHO_INF                # see kernels.ga_steps
        self._model = system.model
        system.use_projection(self.project)
        self.set_step(h)

    def set_step(self, h: float):
        """The step h of the steps that follow (step-size control changes it between steps).
        A kept finite-difference tangent belongs to the old h (it holds β', γ'): dropped."""
        self.h = h
        self.bp = (1 - self.am) / (h * h * self.beta * (1 - self.af))
        self.gp = self.gamma / (h * self.beta)
        self._par = np.array([h, self.am, self.af, self.gamma, self.beta, self.bp, self.gp, self.tol], float)
        self._state[0] = 0

    def step(self, s: Step) -> Step:
        n, nc = self.sys.n, self.sys.n_constraints
        return self._run(s, 1, np.empty(1), np.empty((1, n)), np.empty((1, n)), np.empty((1, nc)))

    def advance(self, s: Step, k: int, T, X, V, L) -> Step:
        """k steps from s: the times and the states after each step into T, X (positions),
        V (velocities) and L (multipliers), rows 0..k−1; returns the last one. One call of the
        compiled kernel (Newton residual evaluations per step: self.iterations), unless a
        subclass overrides `step`, which is then called step by step."""
        if type(self).step is not GeneralizedAlpha.step:
            t0 = s.t
            for i in range(k):
                s.t = t0 + i * self.h                     # not summed step by step: no drift over a chunk
                s = self.step(s)
                T[i], X[i], V[i], L[i] = s.t, s.x, s.xd, s.lam
            return s
        return self._run(s, k, T, X, V, L)

    def _run(self, s: Step, k: int, T, X, V, L) -> Step:
        T[:k] = s.t + self.h * np.arange(1, k + 1)     # not summed step by step: no drift over a chunk
        drives = self.sys.drive_history(T[:k])
        rates = np.zeros_like(drives)
        if self.project:                                # θ̇_d by central differences
            rates[:] = (self.sys.drive_history(T[:k] + 1e-6) - self.sys.drive_history(T[:k] - 1e-6)) / 2e-6
        self.iterations = its = np.zeros(k, dtype=np.int64)
        last = np.empty((2, self.sys.n))
        try:
            done, res = kernels.ga_steps(self.sys.switches, *self._model, drives, rates, s.x, s.xd, s.xdd,
                                         s.a, s.lam, self._par, self.max_iter, self._Sinv, self._state,
                                         X, V, L, its, last, self._M, self._Jc)
        except np.linalg.LinAlgError:
            raise SimulationError(f"the iteration matrix is singular between t = {T[0]:.6g} and {T[k - 1]:.6g} s"
                                  f"{self.hint()}") from None
        if done < k:
            raise SimulationError(f"Newton did not converge at t = {T[done]:.6g} s (residual {res:.3g}, "
                                  f"{self.max_iter} iterations){self.hint()}")
        return Step(T[k - 1], X[k - 1], V[k - 1], last[0], last[1], L[k - 1], int(its[k - 1]))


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
    xdd, lam = index1_solve(system, x, xd, t0, M, f, J, gamma)
    return Step(t0, x, xd, xdd, xdd.copy(), lam)


STIFFENING_PASSES = 3


def index1_solve(system, x, xd, t, M, f, J, gamma):
    """ẍ, λ of [[M, Φ_xᵀ], [Φ_x, 0]] [ẍ; λ] = [f; γ] at (x, ẋ, t). With geometric stiffening f
    depends on ẍ and λ (the body-frame inertial load and the joint reactions): fixed-point
    passes on them, which contract by ~|λ_c K̂_G q| / |M ẍ| (tiny)."""
    nc = len(gamma)
    A = np.block([[M, J.T], [J, np.zeros((nc, nc))]])
    sol = np.linalg.solve(A, np.concatenate([f, gamma]))
    for _ in range(STIFFENING_PASSES if system.stiffened else 0):
        f = system.mass_and_forces(x, xd, t, sol[:system.n], sol[system.n:])[1]
        sol = np.linalg.solve(A, np.concatenate([f, gamma]))
    return sol[:system.n], sol[system.n:]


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
            raise SimulationError(f"joint '{joint.name}' ({joint.kind}) is redundant with the joints before it (singular "
                                  "constraint Jacobian): remove it or replace it by a joint with fewer conditions")
        rows.append(block)
    raise SimulationError("the system matrix is singular: a body has a direction that no mass, joint or "
                          "force determines")
