"""Joints as algebraic constraints Φ(x, t) = 0 between two markers, with their Jacobians.

Every joint is built from two kinds of scalar conditions (Shabana ch. 3 / Nikravesh):
  coincidence  r1 − r2 = 0                          (spherical part)
  perpendicularity d1 · d2 = 0 of body-fixed directions (orientation parts)
A revolute joint with axis a keeps r1 = r2 and a1 ⟂ b2, a1 ⟂ c2 ((a, b, c) an orthonormal
triad, equal on both markers at t = 0). A drive adds sin(θ − θ_d(t)) = (c1·b2) cos θ_d − (b1·b2) sin θ_d.
"""
from __future__ import annotations

import numpy as np

from ffrf.errors import InputError

from .markers import Marker


def triad(axis) -> np.ndarray:
    """Rows a, b, c: a unit axis and two unit vectors perpendicular to it."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    t = np.eye(3)[np.argmin(np.abs(a))]
    b = np.cross(a, t)
    b /= np.linalg.norm(b)
    return np.array([a, b, np.cross(a, b)])


class Joint:
    """Constraint rows between markers m1 and m2; `local[i]` holds marker i's triad (body frame)."""

    n: int

    def __init__(self, name: str, kind: str, m1: Marker, m2: Marker, triads_local, drive=None):
        self.name, self.kind, self.m1, self.m2 = name, kind, m1, m2
        self.t1, self.t2 = triads_local
        self.drive = drive
        self.pairs = {"spherical": [], "revolute": [(0, 1), (0, 2)], "fixed": [(0, 1), (0, 2), (1, 2)],
                      "prismatic": [(0, 1), (0, 2), (1, 2)]}[kind]
        self.coincide = kind != "prismatic"
        self.n = (3 if self.coincide else 2) + len(self.pairs) + (1 if drive is not None else 0)

    def evaluate(self, st, t, with_jacobian=True):
        """Φ (n,) and, with the Jacobian, {body index: ∂Φ/∂(that body's coordinates)}."""
        m1, m2 = self.m1, self.m2
        r1, r2 = m1.position(st), m2.position(st)
        d1 = [m1.direction(st, v) for v in self.t1]
        d2 = [m2.direction(st, v) for v in self.t2]
        # each term: (values, [(marker, row vector/matrix of coefficients, kind, which)])
        rows, terms = [], []
        if self.coincide:
            rows.append(r1 - r2)
            terms.append([(m1, np.eye(3), "r", None), (m2, -np.eye(3), "r", None)])
        if self.kind == "prismatic":             # r2 − r1 stays along the axis a1
            d = r2 - r1
            for k in (1, 2):
                rows.append(np.array([d @ d1[k]]))
                terms.append([(m1, -d1[k][None], "r", None), (m2, d1[k][None], "r", None),
                              (m1, d[None], "d", self.t1[k])])
        for i, j in self.pairs:
            rows.append(np.array([d1[i] @ d2[j]]))
            terms.append([(m1, d2[j][None], "d", self.t1[i]), (m2, d1[i][None], "d", self.t2[j])])
        if self.drive is not None:
            c, s = np.cos(self.drive(t)), np.sin(self.drive(t))
            rows.append(np.array([(d1[2] @ d2[1]) * c - (d1[1] @ d2[1]) * s]))
            terms.append([(m1, c * d2[1][None], "d", self.t1[2]), (m1, -s * d2[1][None], "d", self.t1[1]),
                          (m2, (c * d1[2] - s * d1[1])[None], "d", self.t2[1])])
        phi = np.concatenate(rows)
        if not with_jacobian:
            return phi, None
        out, row = {}, 0
        for r, term in zip(rows, terms):
            k = len(r)
            for marker, coef, kind, local in term:
                if marker.body is None:
                    continue
                J = marker.position_jacobian(st) if kind == "r" else marker.direction_jacobian(st, local)
                B = out.setdefault(marker.body, np.zeros((self.n, J.shape[1])))
                B[row:row + k] += coef @ J
            row += k
        return phi, out


def make_joint(spec: dict, name: str, m1: Marker, m2: Marker, A1, A2, drive=None) -> Joint:
    """A joint from its scene table; the axis (world, at t = 0) is fixed into both bodies."""
    axis = np.asarray(spec["axis"], float)
    if np.linalg.norm(axis) == 0:
        raise InputError(f"joints.{name}.axis", spec["axis"], "must be a nonzero vector")
    T = triad(axis)
    return Joint(name, spec["type"].removeprefix("planar-"), m1, m2, (T @ A1, T @ A2), drive)
