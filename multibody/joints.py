"""Joints as algebraic constraints Φ(x, t) = 0 between two markers, with their Jacobians.

Every joint is built from two kinds of scalar conditions (Shabana ch. 3 / Nikravesh):
  coincidence  r1 − r2 = 0                          (spherical part)
  perpendicularity d1 · d2 = 0 of body-fixed directions (orientation parts)
A revolute joint with axis a keeps r1 = r2 and a1 ⟂ b2, a1 ⟂ c2 ((a, b, c) an orthonormal
triad, equal on both markers at t = 0); a universal joint r1 = r2 and a1 ⟂ b2 with b its second
axis. Which conditions each kind keeps: contracts/joint_kinds.py. A drive adds
sin(θ − θ_d(t)) = (c1·b2) cos θ_d − (b1·b2) sin θ_d.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from contracts.joint_kinds import KINDS, conditions, rows

from .markers import Marker


def triad(axis, second=None) -> np.ndarray:
    """Rows a, b, c: a unit axis, and two unit vectors perpendicular to it (b along `second`,
    which must be perpendicular to the axis, if given)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    b = np.cross(a, np.eye(3)[np.argmin(np.abs(a))]) if second is None else np.asarray(second, float)
    b /= np.linalg.norm(b)
    return np.array([a, b, np.cross(a, b)])


class Joint:
    """Constraint rows between markers m1 and m2; `local[i]` holds marker i's triad (body frame).
    The rows and their Jacobians are evaluated by kernels/joints.py _joints3."""

    def __init__(self, name: str, kind: str, m1: Marker, m2: Marker, triads_local, drive=None):
        self.name, self.kind, self.m1, self.m2 = name, kind, m1, m2
        self.t1, self.t2 = triads_local
        self.drive = drive
        self.slides, self.conditions = KINDS[kind].slides, conditions(kind, False)
        self.n = rows(kind, False, drive is not None)

    def record(self) -> np.ndarray:
        return np.concatenate([np.ravel(self.t1), np.ravel(self.t2)]).astype(float)


def make_joint(spec: dict, name: str, m1: Marker, m2: Marker, A1, A2, drive=None) -> Joint:
    """A joint from its scene table; the axes (world, at t = 0) are fixed into both bodies."""
    axis = np.asarray(spec["axis"], float)
    if np.linalg.norm(axis) == 0:
        raise InputError(f"joints.{name}.axis", spec["axis"], "must be a nonzero vector")
    T = triad(axis, spec.get("axis2"))
    return Joint(name, spec["type"].removeprefix("planar-"), m1, m2, (T @ A1, T @ A2), drive)
