"""Cross-section properties of the seed's beam route (scene key `section`), SI units.

Section axes: y and z of the element frame (eq. 10). For an element in the x–y plane of the
body, y lies in that plane and z is the body's z axis (preprocess/beam/element.element_frame),
so `rectangle = [b, h]` is a box whose edge b lies in the x–y plane and h along z.

  A  = ∫ dA                Iz = ∫ y² dA  (bending in the x–y plane, curvature v'')
  Iy = ∫ z² dA  (bending in the x–z plane, w'')
  J  = Saint-Venant torsion constant (stiffness G J)
  Ip = Iy + Iz = ∫ (y² + z²) dA, the polar moment: the section's torsional inertia is ρ Ip
All three shapes are doubly symmetric, so y, z are principal axes and ∫ y z dA = 0.
"""
from __future__ import annotations

import math

from contracts.errors import InputError

SHAPES = ("rectangle", "circle", "tube", "A")


def rectangle_torsion_constant(b: float, h: float, terms: int = 50) -> float:
    """Saint-Venant J of a b × h rectangle (Timoshenko & Goodier's series, exact to round-off):
    J = a c³/3 [1 − 192 c/(π⁵ a) Σ_{n odd} tanh(nπa/2c)/n⁵], a ≥ c the long and short sides."""
    a, c = max(b, h), min(b, h)
    s = sum(math.tanh(n * math.pi * a / (2 * c)) / n**5 for n in range(1, 2 * terms, 2))
    return a * c**3 / 3 * (1 - 192 * c / (math.pi**5 * a) * s)


def section_properties(section: dict, where: str = "section", need_torsion: bool = True) -> dict:
    """{A, Iy, Iz, J, Ip} of a `section` table: exactly one of rectangle = [b, h], circle = d,
    tube = [d_out, d_in], or A (with Iy, Iz and, for the spatial element, J)."""
    if not isinstance(section, dict):
        raise InputError(where, section, "needs a section table: rectangle, circle, tube or A, Iy, Iz, J")
    present = [k for k in SHAPES if k in section]
    if len(present) != 1:
        raise InputError(where, sorted(section), "needs exactly one of: rectangle = [b, h], circle = d, "
                         "tube = [d_out, d_in], or A = ..., Iy = ..., Iz = ..., J = ...")
    shape = present[0]
    given = sorted(k for k in ("Iy", "Iz", "J") if k in section)
    if shape != "A" and given:
        raise InputError(f"{where}.{given[0]}", section[given[0]], f"is computed from {shape}; give either "
                         f"{shape} or A, Iy, Iz, J")
    if shape == "rectangle":
        b, h = section["rectangle"]
        A, Iz, Iy, J = b * h, h * b**3 / 12, b * h**3 / 12, rectangle_torsion_constant(b, h)
    elif shape == "circle":
        d = section["circle"]
        A, Iy, J = math.pi * d**2 / 4, math.pi * d**4 / 64, math.pi * d**4 / 32
        Iz = Iy
    elif shape == "tube":
        do, di = section["tube"]
        A, Iy, J = math.pi * (do**2 - di**2) / 4, math.pi * (do**4 - di**4) / 64, math.pi * (do**4 - di**4) / 32
        Iz = Iy
    else:
        for key in ("Iy", "Iz") + (("J",) if need_torsion else ()):
            if key not in section:
                raise InputError(f"{where}.{key}", None, "is required with A (Iy, Iz for bending, J for torsion)")
        A, Iy, Iz = section["A"], section["Iy"], section["Iz"]
        J = section.get("J", Iy + Iz)
    return {"A": float(A), "Iy": float(Iy), "Iz": float(Iz), "J": float(J), "Ip": float(Iy + Iz)}
