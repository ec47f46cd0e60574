"""Real CAD parts through `ffrf preprocess`: volume, mass and inertia against OpenCASCADE,
the STEP length unit, and multi-volume STEP files (touching volumes fused, disjoint refused).

The parts (in meshes/) are a crankshaft exported by CATIA (Kurbelwelle.stp,
about 19 x 63 x 18 mm, 2.13e-6 m^3) and t20_data.step (a Rhino part, about 43 x 33 x 37 mm);
both declare millimetres.
"""
import json
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from conftest import PARTS, STEEL, run_ffrf, run_json, solid_body

RHO = STEEL["rho"]

# name -> (file, P2 mesh size in m: keeps each preprocess run at a few seconds)
CAD_PARTS = {
    "crankshaft": (PARTS / "Kurbelwelle.stp", 0.001),
    "t20": (PARTS / "t20_data.step", 0.002),
}


# --- helpers -----------------------------------------------------------------------------------

def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str, list)):
        return json.dumps(v)                # numbers, ASCII strings and flat arrays read the same in TOML
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(c)}" for k, c in v.items()) + " }"
    raise TypeError(v)


def write_scene(path, body):
    path.write_text("[[bodies]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in body.items()))
    return path


def gmsh_json(script: str) -> dict:
    """Run a gmsh snippet in a subprocess (gmsh and OpenCASCADE print on stdout, and gmsh
    keeps global state); the snippet reports with `report(obj)`."""
    head = textwrap.dedent("""
        import json, gmsh
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
        occ = gmsh.model.occ
        report = lambda obj: print("\\nffrf-test-json:" + json.dumps(obj), flush=True)
    """)
    p = subprocess.run([sys.executable, "-c", head + textwrap.dedent(script) + "\ngmsh.finalize()\n"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    found = [ln.split(":", 1)[1] for ln in p.stdout.splitlines() if ln.startswith("ffrf-test-json:")]
    return json.loads(found[-1]) if found else {}


def occ_properties(step) -> dict:
    """Volume (m^3), center of mass (m) and unit-density inertia (m^5) of a STEP file's solids
    as OpenCASCADE computes them, converted to metres on import: independent of ffrf."""
    return gmsh_json(f"""
        gmsh.option.setString("Geometry.OCCTargetUnit", "M")
        occ.importShapes({str(step)!r})
        occ.synchronize()
        vols = [t for _, t in occ.getEntities(3)]
        report({{"n": len(vols), "volume": sum(occ.getMass(3, t) for t in vols),
                           "center": list(occ.getCenterOfMass(3, vols[0])),
                           "inertia": list(occ.getMatrixOfInertia(3, vols[0]))}})
    """)


def write_boxes_step(path, boxes_mm):
    """Boxes (x, y, z, dx, dy, dz in mm) written as separate solids of one STEP file; gmsh
    declares millimetres in the STEP files it writes."""
    adds = "\n".join(f"occ.addBox{tuple(b)}" for b in boxes_mm)
    gmsh_json(adds + f"\nocc.synchronize()\ngmsh.write({str(path)!r})\n")
    assert path.is_file()
    return path


def mesh_components(fe_file) -> int:
    """Connected pieces of the mesh in an FE body file (cells sharing nodes are connected)."""
    with h5py.File(fe_file, "r") as f:
        cells = f["cells"][...]
        n = f["nodes"].shape[0]
    rows = np.repeat(cells[:, 0], cells.shape[1])
    graph = sp.coo_matrix((np.ones(cells.size), (rows, cells.ravel())), shape=(n, n))
    return connected_components(graph, directed=False)[0]


def assert_inertia_physical(J):
    J = np.asarray(J)
    scale = np.trace(J)
    assert np.abs(J - J.T).max() <= 1e-12 * scale, "inertia tensor not symmetric"
    principal = np.linalg.eigvalsh(0.5 * (J + J.T))
    assert principal.min() > 0, f"not positive definite: {principal}"
    a, b, c = principal
    # triangle inequalities of principal moments (A + B >= C, ...): equality only for a plane
    # lamina, so a solid satisfies them strictly; the slack covers round-off only
    for x, y, z in ((a, b, c), (b, c, a), (c, a, b)):
        assert x + y >= z * (1 - 1e-12), principal


# --- the two real parts --------------------------------------------------------------------------

@pytest.fixture(scope="module", params=sorted(CAD_PARTS))
def part(request, tmp_path_factory):
    """Preprocess one real part (order 2), once per module; returns (name, summary, out dir)."""
    name = request.param
    step, size = CAD_PARTS[name]
    d = tmp_path_factory.mktemp(name)
    scene = write_scene(d / "scene.toml", solid_body(name, geometry={"step": str(step)}, size=size, order=2))
    s = run_json("preprocess", scene, "--body", name, "-o", d / f"{name}.fe.h5", cwd=d, timeout=300)
    return name, s, d, occ_properties(step)


def test_cad_volume_is_opencascade_volume(part):
    name, s, _, occ = part
    assert occ["n"] == 1
    # the same kernel computes the same integral on the same shape: round-off only
    assert s["cad_volume"] == pytest.approx(occ["volume"], rel=1e-9)
    if name == "crankshaft":
        # ~19 x 63 x 18 mm, 2.13e-6 m^3: the file's millimetres became metres exactly once
        assert s["cad_volume"] == pytest.approx(2.13e-6, rel=0.01)


def test_meshed_volume_matches_cad(part):
    _, s, _, _ = part
    # P2 (curved) tetrahedra approximate curved CAD faces with an O(h^3) volume error; at
    # these sizes it is ~1e-4, so 0.5 % leaves room for mesher changes but catches a wrong
    # unit, a lost or duplicated volume and straight-sided (P1-geometry) P2 elements
    assert s["volume"] == pytest.approx(s["cad_volume"], rel=5e-3)
    assert s["order"] == 2


def test_mass_is_density_times_volume(part):
    _, s, _, _ = part
    # 1ᵀ M_s 1 = ∫ρ dV and the volume are the same integral over the same curved cells,
    # each exact for the polynomial Jacobian: they agree to round-off
    assert s["mass"] == pytest.approx(RHO * s["volume"], rel=1e-10)


def test_inertia_is_physical(part):
    _, s, _, _ = part
    assert_inertia_physical(s["inertia"])


def test_mass_properties_match_opencascade(part):
    _, s, _, occ = part
    J_occ = RHO * np.array(occ["inertia"]).reshape(3, 3)   # OpenCASCADE's is about the center of mass
    J = np.array(s["inertia"])
    # mesh geometry error O(h^3) plus OpenCASCADE's own integration (fixed-order Gauss on
    # B-spline faces, ~1e-3 on t20): 1 % of the largest moment
    assert np.abs(J - J_occ).max() <= 1e-2 * np.abs(J_occ).max(), (J, J_occ)
    extent = np.cbrt(s["cad_volume"])
    # center of mass to 0.1 % of the part's size (same two error sources)
    assert np.linalg.norm(np.array(s["center_of_mass"]) - occ["center"]) <= 1e-3 * extent


# --- the STEP length unit --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def unit_runs(tmp_path_factory):
    """cad_volume of each part with the declared unit (mm), unit = "mm" and unit = "m". Coarse P1
    meshes with the size scaled with the unit: only the CAD volume is compared."""
    out = {}
    for name, (step, _) in sorted(CAD_PARTS.items()):
        for unit, size in ((None, 0.004), ("mm", 0.004), ("m", 4.0)):
            d = tmp_path_factory.mktemp(f"{name}-{unit}")
            geom = {"step": str(step)} | ({"unit": unit} if unit else {})
            scene = write_scene(d / "scene.toml", solid_body(name, geometry=geom, size=size, order=1))
            out[name, unit] = run_json("preprocess", scene, "--body", name, "-o", d / "p.fe.h5", cwd=d)["cad_volume"]
    return out


@pytest.mark.parametrize("name", sorted(CAD_PARTS))
def test_unit_override_is_applied(unit_runs, name):
    # numbers read as metres instead of millimetres: 1000^3 times the volume. 1 % checks the
    # factor is applied once (not 1, not 1e3 or 1e18); exactness is the next test's job
    assert unit_runs[name, "m"] == pytest.approx(1e9 * unit_runs[name, None], rel=1e-2)
    # naming the declared unit changes nothing
    assert unit_runs[name, "mm"] == unit_runs[name, None]


@pytest.mark.parametrize("name", sorted(CAD_PARTS))
def test_unit_override_is_exact(unit_runs, name):
    # a change of unit is an exact similarity transform: only round-off may remain
    assert unit_runs[name, "m"] == pytest.approx(1e9 * unit_runs[name, None], rel=1e-9)


# --- multi-volume STEP files -------------------------------------------------------------------------

def _bar_scene(d, step, **geom):
    return write_scene(d / "scene.toml", solid_body("bar", geometry={"step": str(step), **geom}, size=0.05))


def test_touching_volumes_fused(tmp_path):
    # a 1 x 0.1 x 0.05 m bar made of two 0.5 m halves that share the face x = 0
    step = write_boxes_step(tmp_path / "halves.step", [(-500, -50, -25, 500, 100, 50), (0, -50, -25, 500, 100, 50)])
    out = tmp_path / "bar.fe.h5"
    s = run_json("preprocess", _bar_scene(tmp_path, step), "--body", "bar", "-o", out, cwd=tmp_path)
    # one conformal mesh: the shared face's nodes belong to both halves
    assert mesh_components(out) == 1
    # a polyhedron: P2 cells represent it exactly, so volume, mass and inertia are exact to round-off
    V = 1.0 * 0.1 * 0.05
    assert s["cad_volume"] == pytest.approx(V, rel=1e-9)
    assert s["volume"] == pytest.approx(V, rel=1e-10)
    m = RHO * V
    assert s["mass"] == pytest.approx(m, rel=1e-10)
    J = np.diag([m * (0.1**2 + 0.05**2), m * (1.0 + 0.05**2), m * (1.0 + 0.1**2)]) / 12
    assert np.abs(np.array(s["inertia"]) - J).max() <= 1e-9 * J.max()
    assert np.abs(s["center_of_mass"]).max() <= 1e-12
    assert_inertia_physical(s["inertia"])


def test_disjoint_volumes_refused_then_allowed(tmp_path):
    # two 0.4 m boxes 0.2 m apart
    step = write_boxes_step(tmp_path / "apart.step", [(-500, -50, -25, 400, 100, 50), (100, -50, -25, 400, 100, 50)])
    out = tmp_path / "out" / "bar.fe.h5"
    p = run_ffrf("preprocess", _bar_scene(tmp_path, step), "--body", "bar", "-o", out, "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: error:"), p.stderr
    assert "bodies.bar.geometry.step" in lines[0] and "disjoint" in lines[0] and "allow_disjoint" in lines[0]
    assert not out.parent.exists() or not any(out.parent.iterdir())

    s = run_json("preprocess", _bar_scene(tmp_path, step, allow_disjoint=True), "--body", "bar", "-o", out,
                 cwd=tmp_path)
    assert mesh_components(out) == 2
    V = 2 * 0.4 * 0.1 * 0.05                    # polyhedra again: exact to round-off
    assert s["volume"] == pytest.approx(V, rel=1e-10)
    assert s["mass"] == pytest.approx(RHO * V, rel=1e-10)


@pytest.mark.parametrize("ranks", [0, 2])
def test_frame_that_leaves_a_piece_free_is_refused(tmp_path, ranks):
    # the two boxes 0.2 m apart, Craig–Bampton held at the left end only: the right box keeps its
    # six rigid motions, K_ii is singular (CHOLMOD stops at the zero pivot; MUMPS under mpirun
    # counts null pivots). Free–free reduces the same body (its zero modes are found and dropped).
    step = write_boxes_step(tmp_path / "apart.step", [(-500, -50, -25, 400, 100, 50), (100, -50, -25, 400, 100, 50)])
    left = {"center": [-0.5, 0.0, 0.0], "select": {"plane": {"point": [-0.5, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}
    body = solid_body("bar", geometry={"step": str(step), "allow_disjoint": True}, size=0.05,
                      interfaces={"A": left}, reduction={"method": "craig-bampton", "modes": 4, "frame": "A"})
    scene = write_scene(tmp_path / "scene.toml", body)
    out = tmp_path / "out" / "bar.rom.h5"
    p = run_ffrf("reduce", scene, "--body", "bar", "-o", out, "--quiet", cwd=tmp_path, mpi=ranks)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.startswith("ffrf: error:")]
    assert len(lines) == 1 and "bodies.bar.reduction.frame" in lines[0] and "free" in lines[0], p.stderr
    assert not out.exists()
