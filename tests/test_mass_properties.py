"""Rigid mass properties from the M_s route against closed forms (docs/design.md section 4)."""
import gmsh
import numpy as np
import pytest

from conftest import STEEL, scene_dict, solid_body
from contracts.scene import scene_from_dict
from preprocess import build_body_model


def box_closed_form(lengths, rho):
    a, b, c = lengths
    m = rho * a * b * c
    return m, np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12


@pytest.mark.parametrize("order", [1, 2])
def test_box_exact(order):
    # P1 and P2 tetrahedra interpolate a polyhedron exactly and M_s is integrated exactly,
    # so only round-off remains: 1e-12 relative.
    lengths = [0.6, 0.1, 0.05]
    scene = scene_from_dict(scene_dict(solid_body(geometry={"box": lengths}, size=0.03, order=order)))
    mp = build_body_model(scene, "bar").mass_properties()
    m, J = box_closed_form(lengths, STEEL["rho"])
    assert mp["mass"] == pytest.approx(m, rel=1e-12)
    assert np.abs(mp["center_of_mass"]).max() < 1e-12 * max(lengths)
    assert np.abs(mp["inertia"] - J).max() < 1e-12 * np.abs(J).max()


def test_offset_box_from_step(tmp_path):
    # An off-centre box read from a STEP file (millimetres): the center of mass and the
    # inertia about it are exact too, and the mm -> m conversion is applied.
    step = tmp_path / "box.step"
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(1000, 2000, 3000, 400, 200, 100)
        gmsh.model.occ.synchronize()
        gmsh.write(str(step))
    finally:
        gmsh.finalize()
    scene = scene_from_dict(scene_dict(solid_body(geometry={"step": str(step)}, size=0.05, order=2)))
    body = build_body_model(scene, "bar")
    mp = body.mass_properties()
    m, J = box_closed_form([0.4, 0.2, 0.1], STEEL["rho"])
    assert mp["mass"] == pytest.approx(m, rel=1e-12)
    assert mp["center_of_mass"] == pytest.approx([1.2, 2.1, 3.05], rel=1e-12)
    assert np.abs(mp["inertia"] - J).max() < 1e-11 * np.abs(J).max()
    assert body.cad_volume == pytest.approx(0.4 * 0.2 * 0.1, rel=1e-12)


def cylinder_errors(order, size, r=0.05, length=0.1):
    scene = scene_from_dict(scene_dict(solid_body(
        geometry={"cylinder": {"radius": r, "length": length, "axis": "x"}}, size=size, order=order)))
    mp = build_body_model(scene, "bar").mass_properties()
    m = STEEL["rho"] * np.pi * r * r * length
    J = np.diag([m * r * r / 2, m * (3 * r * r + length**2) / 12, m * (3 * r * r + length**2) / 12])
    return abs(mp["mass"] / m - 1), np.abs(mp["inertia"] - J).max() / J.max()


@pytest.mark.parametrize("order, min_rate", [(1, 1.5), (2, 3.0)])
def test_cylinder_converges(order, min_rate):
    # Straight P1 facets cut the circle: area error O(h^2). Curved P2 (isoparametric) faces
    # are quadratic arcs: O(h^3) pointwise, O(h^4) in area where the errors cancel. Only the
    # boundary contributes (the interior is exact), so the surface mesh sets the error.
    # Observed least-squares slopes over h = 20, 10, 5 mm (r = 50 mm): P1 1.73, P2 3.48
    # (last halving: 1.96 and 3.93, approaching 2 and 4). We require 1.5 and 3.0.
    sizes = np.array([0.02, 0.01, 0.005])
    errs = np.array([cylinder_errors(order, h) for h in sizes])
    rates = [np.polyfit(np.log(sizes), np.log(e), 1)[0] for e in errs.T]   # least-squares slope
    print(f"P{order} cylinder errors (mass, inertia): {errs.tolist()}, observed orders {rates}")
    assert np.all(errs[1:] < errs[:-1])
    assert min(rates) > min_rate
