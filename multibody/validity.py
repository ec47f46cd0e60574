"""Checks that a run's answer is still valid, made on each chunk of steps; each stops the run
with the time and the knob to turn instead of returning a wrong answer.

- Linear FFRF superposes fixed mode shapes on the body frame, so its answer stands only while
  the elastic displacements are small against the body's size. When they are not (a soft body,
  an overload, a rotating beam past its first bending frequency without geometric stiffening)
  the modal coordinates run away.
- Index-3 generalised-α leaves a step-to-step (period 2h) oscillation of the constraint
  velocities, accelerations and multipliers undamped when ρ∞ = 1 (the trapezoidal limit; Cardona
  & Géradin 1989 show the undamped index-3 Newmark scheme unstable): without the velocity
  projection of kernels.ga_steps the multipliers grow until Newton fails. The projection keeps
  it at round-off; this check is the guard behind it.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import SimulationError

from .generalized_alpha import UNDAMPED_RHO_INF


class DeflectionGuard:
    """max_n |Φ_n q| against `limit` × the body's size (its node cloud's bounding-box diagonal)."""

    def __init__(self, model, limit: float):
        self.limit, self.checks = limit, []
        sys_ = model.system
        for i, (body, rom) in enumerate(zip(sys_.bodies, model.roms)):
            if not rom.n_modes or not rom.n_nodes:
                continue
            Phi = np.asarray(rom.modes, float).reshape(rom.n_nodes, 3, rom.n_modes)
            size = float(np.linalg.norm(np.ptp(rom.nodes, axis=0)))
            amp = np.linalg.norm(Phi, axis=1).max(axis=0)             # max nodal |φ_k| per mode
            f1 = float(np.min(rom.frequencies_hz)) if rom.frequencies_hz.size else 0.0
            self.checks.append((body.name, sys_.modal_slice(i), Phi, amp, size, f1, i))

    def check(self, sys_, t, X, V):
        """Raise SimulationError at the first step of (t, X, V) whose deflection is too large."""
        for name, sl, Phi, amp, size, f1, i in self.checks:
            Q = X[:, sl]
            bound = np.abs(Q) @ amp                                   # ≥ max_n |Φ_n q| per step
            over = np.flatnonzero(bound > self.limit * size)
            for j in over:                                            # exact at the candidates
                d = float(np.linalg.norm(Phi @ Q[j], axis=1).max())
                if d > self.limit * size:
                    raise SimulationError(self._message(sys_, name, d, size, t[j], X[j], V[j], f1, i))

    def _message(self, sys_, name, d, size, t, x, xd, f1, i):
        head = (f"the elastic deflection of body '{name}' reached {d:.3g} m ({100 * d / size:.0f} % of its "
                f"{size:.3g} m size) at t = {t:.6g} s, beyond the small-deformation range of linear modes "
                f"(solver.max_deflection = {self.limit:g})")
        if t == 0.0:                                                  # the start: only the scene puts q there
            return f"{head}; cause: bodies.{name}.initial_modes, the modal coordinates at t = 0, are that large"
        v = sys_.body_velocities(x, xd)[i]                            # planar [Ṙ, θ̇, q̇], 3-D [Ṙ, ω̄, q̇]
        omega = float(abs(v[2]) if sys_.planar else np.linalg.norm(v[3:6]))
        w1 = 2 * np.pi * f1
        soft = (f"loads too large for its stiffness (first elastic frequency {f1:.3g} Hz): check "
                f"bodies.{name}.material.E, the loads and the drive speeds")
        if omega > 0.5 * w1:
            return (f"{head}; likely cause: its rotation rate {omega:.3g} rad/s is near or above its first "
                    f"elastic frequency {w1:.3g} rad/s, which linear FFRF softens: turn on geometric stiffening "
                    f"(bodies.{name}.reduction.geometric_stiffening = true); or {soft}")
        return f"{head}; likely cause: {soft}"


class MultiplierGuard:
    """With ρ∞ > 0.99 (where the 2h mode is not damped), stop when the 2h oscillation of the
    multipliers grows: its size, the second difference |λ_{n+1} − 2λ_n + λ_{n−1}| (h² λ̈ on a
    smooth run, four times the amplitude of a 2h oscillation) over max |λ|, beyond `rel` and
    beyond `growth` × its size over the first 50 steps (which the start-up leaves, undamped at
    ρ∞ = 1: e.g. 0.3 of 4.6 N on the flexible pendulum). Below ρ∞ = 0.99 the method damps the
    mode by ρ∞ per step, and a coarse step's honest second difference must not be taken for it."""

    def __init__(self, rho_inf: float, rel: float = 0.05, growth: float = 4.0):
        self.rho_inf, self.rel, self.growth, self.start = rho_inf, rel, growth, None

    def check(self, t, L):
        """t, L: consecutive steps, the chunk with the two steps before it."""
        if self.rho_inf <= UNDAMPED_RHO_INF or len(L) < 3 or L.shape[1] == 0:
            return
        d2 = np.abs(L[2:] - 2 * L[1:-1] + L[:-2]).max(axis=1) / (np.abs(L).max() + 1e-300)
        if self.start is None:                   # the start-up's oscillation: its first 50 steps
            self.start = float(d2[:50].max())
        bad = np.flatnonzero(d2 > max(self.rel, self.growth * self.start))
        if bad.size:
            j = bad[0] + 1
            raise SimulationError(f"the constraint forces oscillate from step to step, growing, at t = "
                                  f"{t[j]:.6g} s ({d2[j - 1]:.2g} of their size, {self.start:.2g} at the start); "
                                  f"likely cause: rho_inf = {self.rho_inf:g} leaves this oscillation of the "
                                  f"index-3 method undamped: use solver.rho_inf <= {UNDAMPED_RHO_INF:g}")
