"""Applied loads: point forces, torques and spring–dampers between markers, as generalised
forces by virtual work, Q = (∂r/∂x)ᵀ F for a force F at a marker and Q = (∂π/∂x)ᵀ T for a
torque (δπ the virtual rotation of the marker, rigid and elastic parts).

`ForcedSystem` wraps a System or PlanarSystem and adds the loads to its right-hand side and
their potential to its energy (constant forces and springs are conservative).
"""
from __future__ import annotations

import numpy as np

from .rotations import G_bar


class PointForce:
    """A constant world-frame force at a marker."""

    def __init__(self, marker, force):
        self.marker, self.F = marker, np.asarray(force, float)

    def apply(self, sys_, st, x, xd, f):
        mk = self.marker
        if mk.body is None:
            return
        F = self.F[:len(mk.x)]
        f[sys_.slices(mk.body)] += mk.position_jacobian(st).T @ F

    def potential(self, st):
        return -self.F[:len(self.marker.x)] @ self.marker.position(st)


class Torque:
    """A constant world-frame torque at a marker (planar scenes use its z component)."""

    def __init__(self, marker, torque):
        self.marker, self.T = marker, np.asarray(torque, float)

    def apply(self, sys_, st, x, xd, f):
        mk = self.marker
        if mk.body is None:
            return
        sl = sys_.slices(mk.body)
        if len(mk.x) == 2:                    # planar: δπ = δθ + φ_r δq
            f[sl] += mk.angle_jacobian(st) * self.T[2]
            return
        b = st[mk.body]
        # δπ_world = A (2 Ḡ δp + Φ_r δq)
        Jr = np.hstack([np.zeros((3, 3)), 2.0 * b.A @ G_bar(b.p), b.A @ mk.Phi_r])
        f[sl] += Jr.T @ self.T

    def potential(self, st):
        return None                           # not conservative in general: left out of the energy


class SpringDamper:
    """Axial spring–damper between two markers: f = k (l − l0) + c l̇ along the line."""

    def __init__(self, m1, m2, stiffness, damping, length):
        self.m1, self.m2, self.k, self.c, self.l0 = m1, m2, stiffness, damping, length

    def apply(self, sys_, st, x, xd, f):
        r1, r2 = self.m1.position(st), self.m2.position(st)
        d = r2 - r1
        length = np.linalg.norm(d)
        e = d / length if length > 0 else np.zeros_like(d)
        J = {}
        for mk, sign in ((self.m1, -1.0), (self.m2, 1.0)):
            if mk.body is not None:
                J[mk.body] = J.get(mk.body, 0.0) + sign * mk.position_jacobian(st)
        rate = sum(e @ (Jb @ xd[sys_.slices(i)]) for i, Jb in J.items())
        force = self.k * (length - self.l0) + self.c * rate
        for i, Jb in J.items():
            f[sys_.slices(i)] -= force * (Jb.T @ e)

    def potential(self, st):
        d = self.m2.position(st) - self.m1.position(st)
        return 0.5 * self.k * (np.linalg.norm(d) - self.l0) ** 2


class ForcedSystem:
    """A system with applied loads; every other attribute is the wrapped system's."""

    def __init__(self, system, loads: list):
        self._sys, self.loads = system, loads

    def __getattr__(self, name):
        return getattr(self._sys, name)

    def mass_and_forces(self, x, xd, t):
        M, f = self._sys.mass_and_forces(x, xd, t)
        st = self._sys.state(x)
        for load in self.loads:
            load.apply(self._sys, st, x, xd, f)
        return M, f

    def energies(self, x, xd):
        kin, pot, ela = self._sys.energies(x, xd)
        st = self._sys.state(x)
        pot += sum(v for v in (load.potential(st) for load in self.loads) if v is not None)
        return kin, pot, ela
