"""det J of curved (P2) tetrahedra (preprocess/curved_cells.py) and the tetrahedra an
interface's local mesh size adds to the memory estimate (preprocess/local_refinement.py)."""
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import ufl
from scipy.integrate import quad
from ufl.algorithms import compute_form_data

from contracts import p2_tetrahedron as p2
from preprocess import curved_cells, local_refinement

TET = np.array([[0.1, 0.2, 0.0], [1.3, 0.1, 0.2], [0.2, 1.1, 0.1], [0.3, 0.2, 0.9]])


def p2_nodes(vertices):
    """The straight P2 cell on `vertices`: edge nodes at the edge midpoints (dolfinx order)."""
    a, b = np.array(p2.EDGES).T
    return np.vstack([vertices, 0.5 * (vertices[a] + vertices[b])])


def signed_volume(v):
    return np.dot(v[1] - v[0], np.cross(v[2] - v[0], v[3] - v[0])) / 6


def test_straight_cells_have_six_times_their_volume():
    # an affine map: J is the edge matrix everywhere, det J = 6 V (P1 and straight P2 alike)
    xi = curved_cells.quadrature_points()
    for x in (TET, p2_nodes(TET)):
        d = curved_cells.jacobian_determinants(x[None], xi)
        assert np.allclose(d, 6 * signed_volume(TET), rtol=1e-13)
    # two vertices swapped: the same cell numbered the other way round, det J < 0 everywhere;
    # valid (the assembly integrates |det J|), so not inverted
    flipped = TET[[1, 0, 2, 3]]
    assert not curved_cells.inverted(np.stack([p2_nodes(TET), p2_nodes(flipped)])).any()


@pytest.mark.parametrize("d, folds", [(0.0, False), (-0.1, False), (-0.2, False), (0.2, False), (-0.45, True)])
def test_edge_node_moved_towards_a_vertex(d, folds):
    # reference cell, mid-node of edge (0, 1) moved by d along it: on the edge x(t) = t + 4 d t (1 - t),
    # x'(0) = 1 + 4 d, so the map folds near vertex 0 beyond the quarter point (d < -1/4, the
    # quarter-point rule); at d = -0.45 it folds over t < 0.22, where quadrature points lie
    x = p2.reference_nodes(2)
    x[4 + p2.EDGES.index((0, 1)), 0] += d
    mirrored = x[:, [1, 0, 2]]                          # the same fold in a cell of the other orientation
    assert list(curved_cells.inverted(np.stack([x, mirrored]))) == [folds, folds]


def test_quadrature_degrees_are_those_ufl_assembles_with():
    # the forms of preprocess/fe_assembly on P2 geometry (dolfinx's coordinate element): UFL's
    # estimated degrees pick the rules whose points curved_cells checks
    cell = ufl.tetrahedron
    mesh = ufl.Mesh(ufl.VectorElement("Lagrange", cell, 2))
    V_s = ufl.FunctionSpace(mesh, ufl.FiniteElement("Lagrange", cell, 2))
    V = ufl.FunctionSpace(mesh, ufl.VectorElement("Lagrange", cell, 2))
    c = ufl.Coefficient(ufl.FunctionSpace(mesh, ufl.FiniteElement("DG", cell, 0)))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    eps = lambda w: ufl.sym(ufl.grad(w))  # noqa: E731
    forms = [c * ufl.TrialFunction(V_s) * ufl.TestFunction(V_s) * ufl.dx,
             ufl.inner(2 * c * eps(u) + c * ufl.tr(eps(u)) * ufl.Identity(3), eps(v)) * ufl.dx,
             ufl.Constant(mesh) * ufl.dx(domain=mesh)]
    degrees = set()
    for a in forms:
        fd = compute_form_data(a, do_apply_function_pullbacks=True, do_apply_integral_scaling=True,
                               do_apply_geometry_lowering=True, do_estimate_degrees=True)
        degrees |= {i.metadata()["estimated_polynomial_degree"] for d in fd.integral_data for i in d.integrals}
    assert degrees <= set(curved_cells.QUADRATURE_DEGREES)


def test_gmsh_numbering_and_jacobians_agree_with_gmsh():
    # gmsh's own det J of a curved P2 mesh (a cylinder) at the same reference points: the node
    # permutation (from gmsh's reference coordinates) and the formula, against an independent code
    script = textwrap.dedent("""
        import json, numpy as np, gmsh
        from preprocess import curved_cells, meshing
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addCylinder(0, 0, 0, 0, 0, 0.3, 0.1)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.06)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(2)
        xi = curved_cells.quadrature_points()
        _, det, _ = gmsh.model.mesh.getJacobians(11, xi.ravel().tolist())
        ours = curved_cells.jacobian_determinants(meshing.tetra_nodes(), xi)
        print(json.dumps([float(np.abs(ours - det.reshape(ours.shape)).max()), float(np.abs(ours).max()),
                          float(np.ptp(ours, axis=1).max() / np.abs(ours).max())]))
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    diff, scale, spread = map(float, p.stdout.strip().splitlines()[-1].strip("[]").split(","))
    assert spread > 1e-3                               # the cells are curved: det J varies inside them
    assert diff <= 1e-12 * scale                       # the same polynomial: round-off only


# --- local refinement ----------------------------------------------------------------------------

def h_ball(s, h, H, r):
    """add_refinement's size law around a ball, as a function of the distance s from its center."""
    return min(H, h + (H - h) * max(0.0, s - r) / max(r, h))


@pytest.mark.parametrize("h, H, r", [(1e-3, 0.02, 0.01), (1e-5, 0.05, 0.002), (0.004, 0.005, 0.001)])
def test_ball_integral_is_the_integral(h, H, r):
    # ∫ 4π s^2 / h(s)^3 ds by adaptive quadrature, split where the law changes
    R = r + max(r, h)
    f = lambda s: 4 * math.pi * s * s / h_ball(s, h, H, r) ** 3  # noqa: E731
    ref = quad(f, 0, r, epsrel=1e-12)[0] + quad(f, r, R, epsrel=1e-12, limit=200)[0]
    assert local_refinement.ball_integral(h, H, r) == pytest.approx(ref, rel=1e-8)


def test_slab_integral_is_the_integral():
    h, H, area = 1e-4, 0.02, 0.005
    law = lambda d: min(H, h + (H - h) * abs(d) / (local_refinement.PLANE_RAMP * h))  # noqa: E731
    D = local_refinement.PLANE_RAMP * h
    ref = 2 * area * quad(lambda d: law(d) ** -3, 0, D, epsrel=1e-12)[0]
    assert local_refinement.slab_integral(h, H, area) == pytest.approx(ref, rel=1e-8)


def test_refinement_is_capped_by_the_body_and_absent_without_mesh_size():
    box = np.array([[0, 0, 0], [1.0, 0.1, 0.05]])
    itf = {"select": {"within": 10.0}, "center": [0, 0, 0], "mesh_size": 1e-3}
    # a ball far larger than the part: at most the whole part at the local size
    assert local_refinement.inverse_cube_integral(itf, 0.02, 0.005, box) == pytest.approx(0.005 / 1e-9)
    assert local_refinement.inverse_cube_integral({"select": {"within": 0.1}}, 0.02, 0.005, box) == 0
    coarser = itf | {"mesh_size": 0.05}                  # not below the global size: no refinement
    assert local_refinement.inverse_cube_integral(coarser, 0.02, 0.005, box) == 0


def test_projected_area_bounds_plane_sections():
    box = np.array([[0, 0, 0], [1.0, 0.1, 0.05]])
    assert local_refinement.projected_area(box, [1, 0, 0]) == pytest.approx(0.1 * 0.05)
    # the section of a 1 x 0.1 x 0.05 box by the plane x = y has area 0.1 sqrt(2) x 0.05;
    # the projection bounds it
    assert local_refinement.projected_area(box, [1, -1, 0]) >= 0.05 * math.sqrt(2) * 0.1
