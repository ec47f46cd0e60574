"""The scene's primitive solids in their geometry frame, written once: a box (edges along x, y, z)
and a cylinder (along its axis) are centred at the frame's origin. preprocess/geometry.py builds
them from these, and the points a scene puts in them are checked before anything is meshed
(contracts/references.py)."""
from __future__ import annotations

import numpy as np

AXES = {"x": 0, "y": 1, "z": 2}
TOL = 1e-6                    # of the solid's size: never stricter than locating the point in its mesh


def box_corner(box) -> tuple:
    """(the corner with the smallest coordinates, the edge lengths) of geometry.box."""
    size = np.asarray(box, float)
    return tuple(-size / 2), tuple(size)


def cylinder_base(cylinder: dict) -> tuple:
    """(the centre of the base face, the axis vector of length `length`, the radius) of
    geometry.cylinder."""
    d = np.zeros(3)
    d[AXES[cylinder["axis"]]] = cylinder["length"]
    return tuple(-d / 2), tuple(d), cylinder["radius"]


def outside(geometry: dict, x) -> str | None:
    """What a point x (geometry frame, m) misses of a box or cylinder by more than TOL of its size:
    None when it lies in it, or when the geometry is no primitive (a CAD or mesh file: known only
    once read). Any point of the straight-sided mesh of such a solid lies in the solid."""
    x = np.asarray(x, float)
    if "box" in geometry:
        half = np.asarray(geometry["box"], float) / 2
        if np.all(np.abs(x) <= half + TOL * np.linalg.norm(2 * half)):
            return None
        return f"the box {' x '.join(f'{v:g}' for v in 2 * half)} m centred at the origin of its geometry frame"
    if "cylinder" in geometry:
        c = geometry["cylinder"]
        k = AXES[c["axis"]]
        tol = TOL * np.hypot(2 * c["radius"], c["length"])
        radial = np.delete(x, k)
        if abs(x[k]) <= c["length"] / 2 + tol and np.linalg.norm(radial) <= c["radius"] + tol:
            return None
        return (f"the cylinder of radius {c['radius']:g} m and length {c['length']:g} m along {c['axis']}, centred "
                "at the origin of its geometry frame")
    return None
