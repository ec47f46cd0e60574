"""Interface node selection (within, plane, gmsh group), local refinement, .msh input with
units, and per-region materials."""
import gmsh
import numpy as np
import pytest

from conftest import STEEL, run_ffrf, scene_dict, solid_body
from contracts.scene import scene_from_dict
from preprocess import build_body_model

ALU = {"E": 7.0e10, "nu": 0.33, "rho": 2700.0}


def build(**kw):
    return build_body_model(scene_from_dict(scene_dict(solid_body(**kw))), "bar")


def test_plane_and_within_select_exactly_the_geometric_sets():
    itfs = {"left": {"center": [-0.5, 0, 0], "select": {"plane": {"point": [-0.5, 0, 0], "normal": [-2, 0, 0]}}},
            "ball": {"center": [0.5, 0.05, 0.0], "select": {"within": 0.04}}}
    body = build(size=0.03, interfaces=itfs)
    X = body.nodes
    assert set(body.interfaces["left"].nodes) == set(np.flatnonzero(np.abs(X[:, 0] + 0.5) < 1e-12))
    inside = np.linalg.norm(X - [0.5, 0.05, 0.0], axis=1) <= 0.04
    assert set(body.interfaces["ball"].nodes) == set(np.flatnonzero(inside))
    assert body.interfaces["ball"].coupling == "rigid"


def mean_edge_lengths(body):
    """Cell centroids (ncells, 3) and the mean length of each tetrahedron's six edges."""
    v = body.nodes[body.cells[:, :4]]                 # the vertices come first in dolfinx's order
    edges = [np.linalg.norm(v[:, i] - v[:, j], axis=1) for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))]
    return v.mean(axis=1), np.mean(edges, axis=0)


@pytest.mark.parametrize("h", [0.01, 0.005])
def test_local_refinement_follows_the_size_field(h):
    # The size field asks for `mesh_size` inside the ball `within` the interface (here the
    # middle of the bar's end face) and the global size far from it. gmsh's tetrahedra have mean
    # edge lengths near the size asked for (Delaunay meshes of a uniform field: 0.8-1.3 of it),
    # so the ball's cells must average within a factor 1.6 of h whatever h is, and the far part
    # of the bar (beyond the ramp back to the global size) keeps the global size's edges.
    size, r, c = 0.04, 0.02, np.array([-0.5, 0.0, 0.0])
    pin = {"center": list(c), "select": {"within": r}}
    uniform = build(size=size, order=1, interfaces={"pin": pin})
    refined = build(size=size, order=1, interfaces={"pin": {**pin, "mesh_size": h}})
    for body, want in ((refined, h), (uniform, size)):
        x, edge = mean_edge_lengths(body)
        near = np.linalg.norm(x - c, axis=1) < r
        assert near.sum() >= 2 and want / 1.6 < edge[near].mean() < 1.6 * want
    x_u, e_u = mean_edge_lengths(uniform)
    x_r, e_r = mean_edge_lengths(refined)
    far = lambda x: np.abs(x[:, 0]) < 0.3                    # noqa: E731  (> 0.2 m beyond the ramp)
    assert e_r[far(x_r)].mean() == pytest.approx(e_u[far(x_u)].mean(), rel=0.1)


def write_two_region_msh(path, scale=1.0):
    """Two touching boxes (x in [0, 1] steel, [1, 2] alu, 0.1 x 0.1 section) as one conformal
    mesh with volume groups "steel" and "alu" and a surface group "end" at x = 0."""
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        occ = gmsh.model.occ
        a = occ.addBox(0, 0, 0, 1 * scale, 0.1 * scale, 0.1 * scale)
        b = occ.addBox(1 * scale, 0, 0, 1 * scale, 0.1 * scale, 0.1 * scale)
        occ.fragment([(3, a)], [(3, b)])
        occ.synchronize()
        gmsh.model.setPhysicalName(3, gmsh.model.addPhysicalGroup(3, [a]), "steel")
        gmsh.model.setPhysicalName(3, gmsh.model.addPhysicalGroup(3, [b]), "alu")
        end = [t for _, t in gmsh.model.getEntitiesInBoundingBox(-1e-6 * scale, -scale, -scale, 1e-6 * scale,
                                                                  scale, scale, 2)]
        gmsh.model.setPhysicalName(2, gmsh.model.addPhysicalGroup(2, end), "end")
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.05 * scale)
        gmsh.model.mesh.generate(3)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def test_msh_regions_units_and_group_selection(tmp_path):
    msh = write_two_region_msh(tmp_path / "two.msh", scale=1000.0)      # written in millimetres
    body = build(geometry={"msh": str(msh), "unit": "mm"}, order=2, regions={"alu": {"material": ALU}},
                 interfaces={"end": {"center": [0, 0.05, 0.05], "select": {"group": "end"}}})
    mp = body.mass_properties()
    v = 1.0 * 0.1 * 0.1
    # Per-region densities, exact on boxes: m = (rho_steel + rho_alu) V, center of mass shifted
    # towards the steel half: x_c = (rho_s 0.5 + rho_a 1.5) / (rho_s + rho_a).
    assert body.volume == pytest.approx(2 * v, rel=1e-12)
    assert mp["mass"] == pytest.approx((STEEL["rho"] + ALU["rho"]) * v, rel=1e-12)
    xc = (STEEL["rho"] * 0.5 + ALU["rho"] * 1.5) / (STEEL["rho"] + ALU["rho"])
    assert mp["center_of_mass"][0] == pytest.approx(xc, rel=1e-12)
    assert set(body.regions) == {"steel", "alu"}
    assert body.materials["alu"] == ALU and body.materials["steel"] == STEEL
    # The per-cell Lamé parameters are those of each cell's region: steel for x < 1, aluminium beyond.
    lame = lambda m: (m["E"] * m["nu"] / ((1 + m["nu"]) * (1 - 2 * m["nu"])), m["E"] / (2 * (1 + m["nu"])))  # noqa: E731
    x_cell = body.nodes[body.cells[:, :4]].mean(axis=1)[:, 0]
    assert np.allclose(body.cell_lame, np.where((x_cell < 1.0)[:, None], lame(STEEL), lame(ALU)), rtol=1e-15, atol=0)
    # The surface group selects exactly the nodes on the x = 0 face (P2: mid-edge nodes too).
    on_face = set(np.flatnonzero(np.abs(body.nodes[:, 0]) < 1e-12))
    assert set(body.interfaces["end"].nodes) == on_face and len(on_face) > 0


def test_an_interface_that_takes_the_whole_body_is_named(tmp_path):
    """Craig–Bampton with every node on the frame interface leaves no interior DOF: one line that
    says so (it used to read "allowed: <= -1"), exit 2."""
    scene = tmp_path / "s.toml"
    scene.write_text("""
[scene]
t_end = 0.002
[solver]
dt = 1e-3
[[bodies]]
name = "rod"
geometry = { box = [1.0, 0.02, 0.02] }
material = { E = 7.0e10, nu = 0.33, rho = 2700.0 }
mesh = { size = 0.02, order = 1 }
reduction = { method = "craig-bampton", modes = 2, frame = "pin" }
[bodies.interfaces.pin]
center = [-0.5, 0.0, 0.0]
select = { within = 5.0 }
""")
    p = run_ffrf("reduce", scene, "--body", "rod", "-o", tmp_path / "rod.rom.h5", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and "selects (nearly) the whole body" in p.stderr, p.stderr
    assert p.stderr.strip().splitlines()[-1].startswith("ffrf: error: bodies.rod.reduction.modes")
    assert not (tmp_path / "rod.rom.h5").exists()
