"""Applied loads: point forces, torques and spring–dampers between markers, as generalised
forces by virtual work, Q = (∂r/∂x)ᵀ F for a force F at a marker and Q = (∂π/∂x)ᵀ T for a
torque (δπ the virtual rotation of the marker, rigid and elastic parts).

The loads are data; kernels/loads.py evaluates them (_loads3, _loads2) and adds their potential
to the energy (_potential) (constant forces and springs are conservative).
`ForcedSystem` is a System or PlanarSystem with the loads on its right-hand side.
"""
from __future__ import annotations

import numpy as np

from . import kernels


class _ConstantLoad:
    """A constant world-frame vector load at a marker; `code` says which (kernels' load kinds)."""

    code = None

    def __init__(self, marker, value):
        self.marker, self.value = marker, np.asarray(value, float)

    def markers(self):
        return [self.marker]

    def record(self):
        return self.value.copy()


class PointForce(_ConstantLoad):
    """A constant world-frame force at a marker (planar scenes use its x, y components)."""

    code = kernels.FORCE


class Torque(_ConstantLoad):
    """A constant world-frame torque at a marker (planar scenes use its z component)."""

    code = kernels.TORQUE


class SpringDamper:
    """Axial spring–damper between two markers: f = k (l − l0) + c l̇ along the line."""

    code = kernels.SPRING

    def __init__(self, m1, m2, stiffness, damping, length):
        self.m1, self.m2, self.k, self.c, self.l0 = m1, m2, stiffness, damping, length

    def markers(self):
        return [self.m1, self.m2]

    def record(self):
        return np.array([self.k, self.c, self.l0], float)


KINDS = {"force": PointForce, "torque": Torque, "spring-damper": SpringDamper}   # scene forces[].type


class ForcedSystem:
    """A system with applied loads; every attribute is that of the system rebuilt with the loads."""

    def __init__(self, system, loads: list):
        self._sys, self.loads = system.with_loads(loads), loads

    def __getattr__(self, name):
        return getattr(self._sys, name)
