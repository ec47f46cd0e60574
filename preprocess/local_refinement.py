"""How many tetrahedra an interface's local mesh size adds, before meshing.

A mesh of local size h(x) has about TETS_PER_H3 * ∫ h(x)^-3 dV tetrahedra. The size laws are
meshing.add_refinement's: near a ball (radius `within`, or the global size for a group) the
local size h, growing linearly to the global size H over one more radius (at least h); near a
plane, h growing linearly to H over a distance 20 h on each side. The integrals are closed
forms (substituting u = h(x)); each is capped at the body's volume / h^3 (all of it at h).
"""
from __future__ import annotations

import math

import numpy as np

PLANE_RAMP = 20.0                       # the plane slab's ramp, in local sizes (add_refinement)


def ball_integral(h: float, H: float, r: float) -> float:
    """∫ h(x)^-3 dV over a ball of radius r at size h plus the shell where h(x) = h + k t
    (t = distance beyond r, k = (H - h) / max(r, h)) grows to H."""
    k = (H - h) / max(r, h)
    a, b = r - h / k, 1.0 / k                                  # r + t = a + b u,  u = h + k t
    shell = 4 * math.pi / k * (a * a * (h**-2 - H**-2) / 2 + 2 * a * b * (1 / h - 1 / H) + b * b * math.log(H / h))
    return 4 / 3 * math.pi * r**3 / h**3 + shell


def slab_integral(h: float, H: float, area: float) -> float:
    """∫ h(x)^-3 dV over the slab |d| <= 20 h of cross-section `area` where h(x) = h + k |d|."""
    k = (H - h) / (PLANE_RAMP * h)
    return area * (h**-2 - H**-2) / k


def projected_area(box: np.ndarray, normal) -> float:
    """Area of a box (2, 3 corners) projected along `normal`: bounds every plane section of
    what the box holds."""
    n = np.abs(np.asarray(normal, float)) / np.linalg.norm(normal)
    lx, ly, lz = box[1] - box[0]
    return float(n[0] * ly * lz + n[1] * lx * lz + n[2] * lx * ly)


def inverse_cube_integral(itf: dict, size: float, volume: float, box: np.ndarray) -> float:
    """∫ h^-3 dV of one interface's refined region (0 when it asks for no smaller size)."""
    h = itf.get("mesh_size")
    if h is None or h >= size:
        return 0.0
    sel = itf["select"]
    if "plane" in sel:
        value = slab_integral(h, size, projected_area(box, sel["plane"]["normal"]))
    else:
        value = ball_integral(h, size, sel.get("within", size))
    return min(value, volume / h**3)


def smallest(fits, h: float, size: float, steps: int = 60) -> float:
    """The smallest local size in [h, size] with fits(local size) true, by bisection in log h."""
    lo, hi = math.log(h), math.log(size)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(math.exp(mid)) else (mid, hi)
    return math.exp(hi)
