"""Bodies from FE exports (preprocess/fe_import): Abaqus's block (tests/data/interop/README.md)
and decks the tests run through CalculiX, checked against physics, against ffrf's own
discretisation and against CalculiX's own eigenvalues."""
import csv
import re
import json
import shutil
import subprocess

import numpy as np
import pytest
import scipy.sparse as sp
from mpi4py import MPI

from conftest import ROOT, run_ffrf, run_json
from contracts.errors import InputError
from contracts.hashing import body_input_hash
from contracts.progress import Progress
from contracts.scene import scene_from_dict
from preprocess.fe_import.fe_body import lumped_inertia_gap

DATA = ROOT / "tests" / "data" / "interop"
RHO, E, NU = 2900.0, 2e11, 0.3            # the decks' material "steel" (SI: m, kg, N, Pa)
A, B, C = 4.0, 1.0, 1.0                   # the block's edges along x, y, z
MASS = RHO * A * B * C                    # 11 600 kg


def abaqus_body(kind="C3D10", **extra):
    body = {"name": "block", "fe_model": {"format": "abaqus", "inp": f"block{kind}.inp",
                                          "mass": f"block{kind}_MASS1.mtx", "stiffness": f"block{kind}_STIF1.mtx"},
            "reduction": {"method": "free-free", "modes": 6}}
    body.update(extra)
    return body


def imported(body, base=DATA, progress=None):
    from preprocess.fe_import import import_body_model
    return import_body_model(scene_from_dict({"bodies": [body]}, base_dir=base), body["name"], progress)


def lowest_eigenvalues(K, M, k=12):
    """The k lowest ω² of (K, M), free–free: shift-invert below zero (reduce/eigensolver.py)."""
    from reduce.eigensolver import shift_invert_solver
    n = K.shape[0]
    sigma = -1e-7 * K.diagonal().mean() / M.diagonal().mean()
    solver = shift_invert_solver(MPI.COMM_WORLD, K, M, n, sigma)
    lam, _, _ = solver.solve(k)
    solver.destroy()
    return lam


def elastic_hz(lam):
    """The six rigid-body modes are near zero (round-off of K's rigid-motion residual,
    |ω²| <= 1e-9 of the first elastic one); the frequencies of the others."""
    assert np.all(np.abs(lam[:6]) <= 1e-9 * lam[6]) and lam[6] > 0, lam[:7]
    return np.sqrt(lam[6:]) / (2 * np.pi)


# --- the Abaqus block: mass properties -------------------------------------------------------

UNIFORM = MASS / 12 * np.diag([B**2 + C**2, A**2 + C**2, A**2 + B**2])      # about the centre


@pytest.mark.parametrize("kind", ["C3D10", "C3D20"])
def test_abaqus_consistent_mass_gives_the_uniform_block_exactly(kind):
    """Isoparametric shape functions sum to one and interpolate x, so 1ᵀM_s1, Xᵀ M_s 1 and
    Xᵀ M_s X are ∫ρ dV, ∫ρ x dV and ∫ρ x xᵀ dV: integrands of degree <= 2 in x on straight-sided
    elements, which the elements' mass quadratures integrate exactly. Round-off: 16 printed
    digits, sums over ~1e3 entries."""
    fe = imported(abaqus_body(kind))
    mp = fe.mass_properties()
    assert mp["mass"] == pytest.approx(MASS, rel=1e-12)
    assert np.allclose(mp["center_of_mass"], [A / 2, B / 2, C / 2], rtol=0, atol=1e-12 * A)
    assert np.allclose(mp["inertia"], UNIFORM, rtol=0, atol=1e-11 * UNIFORM.max())
    assert fe.volume == pytest.approx(A * B * C, rel=1e-12)


def test_abaqus_c3d4_lumped_mass_is_the_row_sum_lumping():
    """The C3D4 export is diagonal (lumped: a quarter of each element's mass at each corner).
    Mass and first moment stay exact (a tetrahedron's centroid is its corners' mean); the second
    moments exceed the uniform block's by (1/5) Σ_e m_e Σ_v (x_v − c_e)(x_v − c_e)ᵀ, the
    difference of the lumped ((m_e/4) Σ_v x_v x_vᵀ) and exact ((m_e/20)(Σ_v x_v x_vᵀ + 16 c_e c_eᵀ))
    tetrahedron."""
    fe = imported(abaqus_body("C3D4"))
    assert (fe.M_s - sp.diags(fe.M_s.diagonal())).nnz == 0
    mp = fe.mass_properties()
    assert mp["mass"] == pytest.approx(MASS, rel=1e-12)
    assert np.allclose(mp["center_of_mass"], [A / 2, B / 2, C / 2], rtol=0, atol=1e-12 * A)
    corners = fe.nodes[fe.cells]                                       # (cells, 4, 3)
    a, b, c, d = (corners[:, k] for k in range(4))
    m_e = RHO * np.abs(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)) / 6
    r = corners - corners.mean(axis=1, keepdims=True)
    dP = np.einsum("e,evk,evl->kl", m_e, r, r) / 5
    want = UNIFORM + np.trace(dP) * np.eye(3) - dP
    assert np.allclose(mp["inertia"], want, rtol=0, atol=1e-11 * want.max())
    # the import reports that gap against its elements (which tile the block: UNIFORM)
    gap = lumped_inertia_gap(fe.M_s, fe.nodes, fe.elements)
    assert gap == pytest.approx(np.abs(want - UNIFORM).max() / UNIFORM.max(), rel=1e-9) and gap > 1e-3


def test_consistent_mass_reports_no_lumping_and_the_rotor_reports_its_own():
    """A consistent (non-diagonal) mass has no lumping gap; the ANSYS rotor's lumped Hex8 mass has
    one, of the size of its element's second moments (below 20 %)."""
    fe = imported(abaqus_body("C3D10"))
    assert lumped_inertia_gap(fe.M_s, fe.nodes, fe.elements) is None
    rotor = imported(ansys_rotor())
    gap = lumped_inertia_gap(rotor.M_s, rotor.nodes, rotor.elements)
    assert gap is not None and 0 < gap < 0.2


# --- the Abaqus block: free–free frequencies against ffrf's own discretisation ---------------

def test_abaqus_c3d10_frequencies_match_ffrf_on_the_same_mesh_and_bracket_its_own_mesh():
    """(1) ffrf's P2 assembly (dolfinx) on the export's own nodes and cells gives the export's
    frequencies to 1e-9: both integrate the P2 tetrahedron's K and M exactly, the export has 16
    digits, the eigensolver's tolerance is 1e-10 (this also checks the C3D10 -> dolfinx node
    order). (2) Against ffrf's own mesh of a `box` of the same size and material (P2,
    mesh size 0.25): conforming P2 with consistent mass is a Rayleigh–Ritz approximation, so the
    coarse export (one quadratic element through the 1 m section) lies above the converged
    frequencies, less the reference's own error (5e-3: its torsion moved 4.9e-3 from size 0.5 to
    0.25), and within a loose 5 % of them (that coarse mesh's P2 discretisation error)."""
    import ufl
    from dolfinx.mesh import create_mesh, meshtags

    from contracts.parallel import gather_csr
    from preprocess import fe_assembly
    from preprocess.body_model import build_body_model

    fe = imported(abaqus_body("C3D10"))
    f_import = elastic_hz(lowest_eigenvalues(fe.K, fe.M))

    mesh = create_mesh(MPI.COMM_WORLD, fe.cells, fe.nodes, ufl.Mesh(ufl.VectorElement("Lagrange", ufl.tetrahedron, 2)))
    n_cells = mesh.topology.index_map(3).size_local
    tags = meshtags(mesh, 3, np.arange(n_cells, dtype=np.int32), np.ones(n_cells, dtype=np.int32))
    V_s, V = fe_assembly.function_spaces(mesh, 2)
    rho, lam, mu = fe_assembly.material_fields(mesh, tags, {1: {"E": E, "nu": NU, "rho": RHO}})
    M_s = gather_csr(MPI.COMM_WORLD, fe_assembly.scalar_mass(V_s, rho))
    K = gather_csr(MPI.COMM_WORLD, fe_assembly.stiffness(V, lam, mu))
    f_same = elastic_hz(lowest_eigenvalues(K, sp.kron(M_s, sp.identity(3), format="csr")))
    assert np.allclose(f_import, f_same, rtol=1e-9, atol=0)

    own = scene_from_dict({"bodies": [{"name": "box", "geometry": {"box": [A, B, C]},
                                       "material": {"E": E, "nu": NU, "rho": RHO}, "mesh": {"size": 0.25, "order": 2}}]})
    box = build_body_model(own, "box")
    f_own = elastic_hz(lowest_eigenvalues(box.K, box.M))
    assert np.all(f_import >= f_own * (1 - 5e-3)), f_import / f_own
    assert np.all(f_import <= f_own * 1.05), f_import / f_own


def test_abaqus_block_converges_from_c3d4_through_c3d10_to_c3d20():
    """The block's first six elastic free–free frequencies from the three Abaqus exports approach
    ffrf's converged P2 box (size 0.25) in the order C3D4 (linear, locking: +3 to +18 %), C3D10
    (+0.6 to +2.8 %), C3D20 (+0.3 to +1.3 %): each error no larger than the coarser element's
    (modes by frequency rank), all from above (Rayleigh–Ritz for conforming elements; the C3D4
    export's lumped mass lowers its frequencies, its stiffness's locking raises them more), and
    C3D20 within 1.5 % (twenty quadratic bricks, two through the section)."""
    from preprocess.body_model import build_body_model

    own = scene_from_dict({"bodies": [{"name": "box", "geometry": {"box": [A, B, C]},
                                       "material": {"E": E, "nu": NU, "rho": RHO}, "mesh": {"size": 0.25, "order": 2}}]})
    box = build_body_model(own, "box")
    ref = elastic_hz(lowest_eigenvalues(box.K, box.M))[:6]
    errors = []
    for kind in ("C3D4", "C3D10", "C3D20"):
        fe = imported(abaqus_body(kind))
        f = elastic_hz(lowest_eigenvalues(fe.K, sp.kron(fe.M_s, sp.identity(3), format="csr")))[:6]
        assert np.all(f >= ref * (1 - 5e-3)), (kind, f / ref)       # less the reference's own error
        errors.append(f / ref - 1)
    assert np.all(errors[0] >= errors[1] - 5e-3) and np.all(errors[1] >= errors[2] - 5e-3), errors
    assert np.all(errors[2] < 0.015), errors[2]


def test_abaqus_block_clamped_at_its_left_face_converges_too(tmp_path):
    """The same with the left face held rigidly (a Craig–Bampton frame on the face x = 0, rigid
    coupling as an RBE2): its first four fixed-interface frequencies, C3D4 → C3D10 → C3D20,
    toward ffrf's own P2 box with the same interface, from above, C3D20 within 1.5 %."""
    from ffrf.pipeline import body_roms

    def clamped(body, x0):
        body = {**body, "reduction": {"method": "craig-bampton", "modes": 4, "frame": "left"},
                "interfaces": {"left": {"center": [x0, 0.5 * B if x0 == 0 else 0.0, 0.5 * C if x0 == 0 else 0.0],
                                        "select": {"plane": {"point": [x0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}},
                                        "coupling": "rigid"}}}
        rom = body_roms(scene_from_dict({"bodies": [body]}, base_dir=DATA), tmp_path)[body["name"]]
        return np.sort(rom.frequencies_hz)[:4]

    ref = clamped({"name": "box", "geometry": {"box": [A, B, C]}, "material": {"E": E, "nu": NU, "rho": RHO},
                   "mesh": {"size": 0.25, "order": 2}}, -A / 2)
    errors = [clamped(abaqus_body(kind), 0.0) / ref - 1 for kind in ("C3D4", "C3D10", "C3D20")]
    assert all(np.all(e >= -5e-3) for e in errors), errors
    assert np.all(errors[0] >= errors[1] - 5e-3) and np.all(errors[1] >= errors[2] - 5e-3), errors
    assert np.all(errors[2] < 0.015), errors[2]


# --- CalculiX: matrices from *FREQUENCY, SOLVER=MATRIXSTORAGE, eigenvalues from *FREQUENCY -----

CCX_E, CCX_NU, CCX_RHO = 2.1e11, 0.3, 7850.0
CCX_BOX = (0.4, 0.1, 0.1)


# gmsh's 10-node tetrahedron numbers its last two edge nodes (2-3, 1-3) the other way round from
# VTK's (1-3, 2-3) (gmsh reference manual, "Node ordering"; VTK's vtkQuadraticTetra)
GMSH_TO_VTK_TET10 = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]


def box_deck(size=0.05):
    """The *NODE, *ELEMENT (C3D10), *NSET (the x = 0 face) and material lines of a gmsh P2 box.
    VTK's quadratic tetrahedron's node order is C3D10's."""
    from preprocess.gmsh_api import gmsh
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.occ.addBox(0, 0, 0, *CCX_BOX)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", size)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(2)
        _, x, _ = gmsh.model.mesh.getNodes()
        types, _, conn = gmsh.model.mesh.getElements(3)
        tags, _, _ = gmsh.model.mesh.getNodes()
    finally:
        gmsh.finalize()
    X = x.reshape(-1, 3)
    order = np.argsort(tags)
    X, tags = X[order], tags[order]
    gmsh_tet10 = conn[list(types).index(11)].reshape(-1, 10)
    cells = gmsh_tet10[:, GMSH_TO_VTK_TET10]
    lines = ["*NODE"] + [f"{t}, {p[0]:.17g}, {p[1]:.17g}, {p[2]:.17g}" for t, p in zip(tags, X)]
    lines += ["*ELEMENT, TYPE=C3D10, ELSET=EALL"] + [", ".join(map(str, [k + 1, *c])) for k, c in enumerate(cells)]
    lines += ["*NSET, NSET=END0"] + [str(t) for t, p in zip(tags, X) if abs(p[0]) < 1e-12]
    lines += ["*MATERIAL, NAME=STEEL", "*ELASTIC", f"{CCX_E}, {CCX_NU}", "*DENSITY", f"{CCX_RHO}",
              "*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL"]
    return "\n".join(lines) + "\n"


def run_ccx(folder, job, deck):
    (folder / f"{job}.inp").write_text(deck)
    p = subprocess.run(["ccx", "-i", job], cwd=folder, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "Job finished" in p.stdout, p.stdout[-500:] + p.stderr


def dat_frequencies_hz(text):
    """The CYCLES/TIME column of the .dat's eigenvalue table (CalculiX 2.20: mode, eigenvalue,
    rad/time, cycles/time, imaginary part; 7 significant digits)."""
    table = text.split("E I G E N V A L U E   O U T P U T")[1].split("P A R T I C I P A T I O N")[0]
    rows = [ln.split() for ln in table.splitlines() if re.match(r"\s+\d+\s+[-\d.]", ln)]
    return np.array([float(r[3]) for r in rows])


@pytest.fixture(scope="module")
def calculix_box(tmp_path_factory):
    if shutil.which("ccx") is None:
        pytest.skip("CalculiX (ccx) is not installed: `make setup` installs calculix-ccx")
    folder = tmp_path_factory.mktemp("ccx")
    deck = box_deck()
    run_ccx(folder, "box", deck + "*STEP\n*FREQUENCY, SOLVER=MATRIXSTORAGE\n*END STEP\n")
    run_ccx(folder, "freq", deck + "*STEP\n*FREQUENCY\n12\n*END STEP\n")
    return folder


def calculix_body(**extra):
    body = {"name": "box", "fe_model": {"format": "calculix", "inp": "box.inp"},
            "reduction": {"method": "free-free", "modes": 6}}
    body.update(extra)
    return body


def test_calculix_import_matches_calculix_frequencies_and_mass(calculix_box):
    """ffrf's free–free frequencies of CalculiX's own matrices equal CalculiX's *FREQUENCY
    results to its printed 7 digits (half a unit of the 7th: 5e-7 relative). Its C3D10 mass is
    integrated on 4 points: M is only positive semi-definite, which the import says and the
    negative shift allows; the 4-point rule is exact to degree 2, so the box's mass properties
    stay exact (1e-11: 13 printed digits)."""
    stream = __import__("io").StringIO()
    fe = imported(calculix_body(), calculix_box, Progress(stream=stream))
    assert "mass matrix is singular" in stream.getvalue()
    f_ffrf = elastic_hz(lowest_eigenvalues(fe.K, fe.M))
    f_ccx = dat_frequencies_hz((calculix_box / "freq.dat").read_text())[6:]
    assert len(f_ccx) == 6
    assert np.allclose(f_ffrf, f_ccx, rtol=5e-7, atol=0), f_ffrf / f_ccx - 1
    a, b, c = CCX_BOX
    m = CCX_RHO * a * b * c
    mp = fe.mass_properties()
    assert mp["mass"] == pytest.approx(m, rel=1e-11)
    assert np.allclose(mp["center_of_mass"], [a / 2, b / 2, c / 2], rtol=0, atol=1e-11 * a)
    J = m / 12 * np.diag([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    assert np.allclose(mp["inertia"], J, rtol=0, atol=1e-10 * J.max())


def test_calculix_craig_bampton_on_a_node_set(calculix_box, tmp_path):
    """Craig–Bampton with the frame on the deck's *NSET of the x = 0 face: a clamped 0.4 m steel
    cantilever of 0.1 m square section. Its first bending frequency is Euler–Bernoulli's
    1.875²/(2π) sqrt(EI/(ρAL⁴)) within 10 % (at L/h = 4 shear and rotary inertia lower it by a
    few percent, Timoshenko; the rigidly held face raises it); the ROM keeps the body's mass and
    has stress modes (the deck's *ELASTIC, confirmed by K: CalculiX's C3D10 is the P2 element)."""
    from reduce import reduce_body
    body = calculix_body(reduction={"method": "craig-bampton", "modes": 4, "frame": "root"},
                         interfaces={"root": {"center": [0.0, 0.05, 0.05], "select": {"nset": "END0"}}})
    scene = scene_from_dict({"bodies": [body]}, base_dir=calculix_box)
    out = reduce_body(scene, "box", tmp_path / "box.rom.h5", tmp_path / "build")
    a, b, _ = CCX_BOX
    f_eb = 1.875104**2 / (2 * np.pi) * np.sqrt(CCX_E * b**4 / 12 / (CCX_RHO * b**2 * a**4))
    assert out["frequencies_hz"][0] == pytest.approx(f_eb, rel=0.10)
    from contracts.rom import read_rom
    rom = read_rom(tmp_path / "box.rom.h5")
    assert rom.mass_properties["mass"] == pytest.approx(CCX_RHO * np.prod(CCX_BOX), rel=1e-11)
    assert rom.stress_modes is not None and rom.stress_note.startswith("stresses from the C3D10 elements")


# --- end to end through the CLI --------------------------------------------------------------

SCENE = """
[scene]
t_end = 0.01
gravity = [0.0, -9.81, 0.0]
[solver]
dt = 1.0e-3
[[bodies]]
name = "block"
fe_model = {{ format = "abaqus", inp = "blockC3D10.inp", mass = "blockC3D10_MASS1.mtx", stiffness = "{stiffness}", unit = "m" }}
reduction = {{ method = "craig-bampton", modes = 4, frame = "pin" }}
[bodies.interfaces.pin]
center = [0.0, 0.5, 0.5]
select = {{ plane = {{ point = [0.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
[[joints]]
type = "revolute"
bodies = ["ground", "block.pin"]
axis = [0.0, 0.0, 1.0]
[[sensors]]
name = "tip"
body = "block"
point = [4.0, 0.5, 0.5]
"""


def block_folder(tmp_path, kind="C3D10"):
    for f in DATA.glob(f"block{kind}*"):
        shutil.copy(f, tmp_path / f.name)
    return tmp_path


def test_imported_block_pinned_at_one_end_falls_through_the_cli(tmp_path):
    folder = block_folder(tmp_path)
    scene = folder / "scene.toml"
    scene.write_text(SCENE.format(stiffness="blockC3D10_STIF1.mtx"))
    summary = run_json("simulate", scene, "--out", folder / "out", cwd=folder)
    assert summary["steps"] == 10
    with open(folder / "out" / "sensors.csv") as f:
        rows = list(csv.DictReader(f))
    d = np.array([[float(r[f"tip.d{k}"]) for k in "xyz"] for r in rows])
    assert np.isfinite(d).all() and np.abs(d).max() > 0
    # the FE file is cached under the input hash: a second reduce reads it
    again = run_ffrf("reduce", scene, "--body", "block", cwd=folder)
    assert again.returncode == 0 and "is up to date" in again.stderr, again.stderr


def test_input_hash_covers_the_export_files_and_settings(tmp_path):
    folder = block_folder(tmp_path)
    body = abaqus_body()
    h0 = body_input_hash(scene_from_dict({"bodies": [body]}, base_dir=folder), body)
    with open(folder / "blockC3D10_MASS1.mtx", "a") as f:
        f.write("1 1 0.0\n")
    h1 = body_input_hash(scene_from_dict({"bodies": [body]}, base_dir=folder), body)
    body["fe_model"]["unit"] = "mm"
    h2 = body_input_hash(scene_from_dict({"bodies": [body]}, base_dir=folder), body)
    assert len({h0, h1, h2}) == 3


def test_geometric_stiffening_of_an_import_is_accepted_by_the_scene():
    """Whether an import's stresses are available is known once K is read (its elements and
    material, preprocess/fe_import/elastic.py): the scene takes the flag."""
    body = abaqus_body(reduction={"method": "free-free", "modes": 6, "geometric_stiffening": True})
    assert scene_from_dict({"bodies": [body]}, base_dir=DATA).body("block")["reduction"]["geometric_stiffening"]


# --- bad input: one line, exit 2 -------------------------------------------------------------

def _five_columns(text, labels_shift=0):
    """An Abaqus FORMAT=MATRIX INPUT file (node, dof, node, dof, value) of a coordinate one."""
    out = []
    for line in text.splitlines():
        r, c, v = line.split()
        r, c = int(r) - 1, int(c) - 1
        out.append(f"{r // 3 + 1 + labels_shift}, {r % 3 + 1}, {c // 3 + 1}, {c % 3 + 1}, {v}")
    return "\n".join(out) + "\n"


def _missing(folder):
    (folder / "blockC3D10_STIF1.mtx").unlink()
    return "blockC3D10_STIF1.mtx", "does not exist"


def _foreign_node(folder):
    text = (folder / "blockC3D10_STIF1.mtx").read_text()
    (folder / "foreign.mtx").write_text(_five_columns(text, labels_shift=9000))
    return "foreign.mtx", "is not in the .inp"


def _asymmetric(folder):
    lines = (folder / "blockC3D10_STIF1.mtx").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.split()[0] != ln.split()[1])
    r, c, v = lines[k].split()
    lines[k] = f"{r} {c} {2 * float(v):.16e}"
    (folder / "asym.mtx").write_text("\n".join(lines) + "\n")
    return "asym.mtx", "asymmetry"


def _mismatched(folder):
    shutil.copy(DATA / "blockC3D4_STIF1.mtx", folder / "c3d4.mtx")
    return "c3d4.mtx", "mismatched DOF counts"


@pytest.mark.parametrize("make", [_missing, _foreign_node, _asymmetric, _mismatched])
def test_bad_export_is_one_line_exit_2(tmp_path, make):
    folder = block_folder(tmp_path)
    stiffness, words = make(folder)
    scene = folder / "scene.toml"
    scene.write_text(SCENE.format(stiffness=stiffness))
    p = run_ffrf("preprocess", scene, "--body", "block", "--quiet", cwd=folder)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "bodies.block.fe_model.stiffness" in lines[0] and words in lines[0], p.stderr


def test_unknown_format_is_one_line_exit_2(tmp_path):
    folder = block_folder(tmp_path)
    scene = folder / "scene.toml"
    scene.write_text(SCENE.format(stiffness="blockC3D10_STIF1.mtx").replace('format = "abaqus"', 'format = "marc"'))
    p = run_ffrf("preprocess", scene, "--body", "block", "--quiet", cwd=folder)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "bodies.block.fe_model.format" in lines[0] and "abaqus, calculix" in lines[0], p.stderr


# --- ANSYS: the rotor ------------------------------------------------------------------------

def ansys_rotor(**fe):
    return {"name": "rotor", "fe_model": {"format": "ansys", "mass": "rotorAnsysMassMatrixSparse.txt",
                                          "stiffness": "rotorAnsysStiffnessMatrixSparse.txt",
                                          "dof_map": "rotorAnsysMatrixDofMappingVector.txt",
                                          "nodes": "rotorAnsysNodalCoordinates.txt",
                                          "elements": "rotorAnsysElements.txt", **fe},
            "reduction": {"method": "free-free", "modes": 6}}


def test_ansys_rotor_gives_its_first_elastic_frequency():
    """The rotor's first elastic free–free frequency from the ANSYS matrices is 104.637 Hz, a pair
    (tests/data/interop/README.md): to half a unit of its last printed digit. Its mass matrix is
    lumped: M_s is the diagonal, the same for x, y, z (ANSYS's export of a lumped mass)."""
    body = imported(ansys_rotor())
    assert len(body.nodes) == 115 and body.order == 1
    assert (body.M_s - sp.diags(body.M_s.diagonal())).count_nonzero() == 0
    f = elastic_hz(lowest_eigenvalues(body.K, sp.kron(body.M_s, sp.identity(3), format="csr")))
    assert abs(f[0] - 104.637) < 5e-4 and abs(f[1] - 104.637) < 5e-4, f[:3]
    assert f[2] > 1.5 * f[0]


def test_ansys_rotor_reduces_and_simulates_through_the_cli(tmp_path):
    for f in DATA.glob("rotorAnsys*"):
        shutil.copy(f, tmp_path / f.name)
    scene = tmp_path / "rotor.toml"
    fe = ansys_rotor()["fe_model"]
    scene.write_text("[scene]\nt_end = 0.01\ngravity = [0.0, 0.0, -9.81]\n[accuracy]\nestimate = false\n"
                     "[[bodies]]\nname = \"rotor\"\nreduction = { method = \"free-free\", modes = 4 }\n"
                     "[bodies.fe_model]\n" + "".join(f'{k} = "{v}"\n' for k, v in fe.items()))
    s = run_json("reduce", scene, "--body", "rotor", cwd=tmp_path)
    assert abs(s["frequencies_hz"][0] - 104.637) < 5e-4
    run_json("simulate", scene, "--out", tmp_path / "out", cwd=tmp_path)


@pytest.mark.parametrize("edit, field, words", [
    (lambda d: (d / "rotorAnsysMatrixDofMappingVector.txt").write_text(
        (d / "rotorAnsysMatrixDofMappingVector.txt").read_text().replace("115 1", "114 1", 1)),
     "fe_model.dof_map", "114 x 1, 115 entries"),
    (lambda d: (d / "rotorAnsysElements.txt").write_text(
        (d / "rotorAnsysElements.txt").read_text().replace("Hex8", "Wedge6", 1)), "fe_model.elements", "Wedge6"),
    (lambda d: (d / "rotorAnsysMassMatrixSparse.txt").write_text("not a matrix\n"), "fe_model.mass", "MatrixMarket"),
])
def test_bad_ansys_export_is_one_line_exit_2(tmp_path, edit, field, words):
    for f in DATA.glob("rotorAnsys*"):
        shutil.copy(f, tmp_path / f.name)
    edit(tmp_path)
    scene = tmp_path / "rotor.toml"
    fe = ansys_rotor()["fe_model"]
    scene.write_text("[[bodies]]\nname = \"rotor\"\nreduction = { method = \"free-free\", modes = 4 }\n"
                     "[bodies.fe_model]\n" + "".join(f'{k} = "{v}"\n' for k, v in fe.items()))
    p = run_ffrf("preprocess", scene, "--body", "rotor", "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and words in lines[0], p.stderr


# --- Nastran: a bulk data deck with DMIG matrices, written by pyNastran ------------------------

def nastran_block(folder, field_width=16):
    """The Abaqus C3D10 block as a Nastran deck written by pyNastran: its GRIDs, CTETRAs (the
    same corner-then-edge node order), and its K and M as symmetric DMIG matrices KAAX, MAAX
    (upper triangles, large-field double precision: 11 significant digits)."""
    from pyNastran.bdf.bdf import BDF

    fe = imported(abaqus_body("C3D10"))
    labels = np.arange(1, len(fe.nodes) + 1)
    model = BDF(debug=None)
    for label, x in zip(labels, fe.nodes):
        model.add_grid(int(label), list(map(float, x)))
    model.add_mat1(1, E, None, NU, rho=RHO)
    model.add_psolid(1, 1)
    from preprocess.fe_import.fe_body import ABAQUS_TO_DOLFINX_TET10
    deck_order = np.argsort(ABAQUS_TO_DOLFINX_TET10)
    for eid, cell in enumerate(fe.cells[:, deck_order], start=1):
        model.add_ctetra(eid, 1, [int(labels[i]) for i in cell])
    M = sp.kron(fe.M_s, sp.identity(3), format="coo")
    for name, A in (("KAAX", sp.triu(fe.K).tocoo()), ("MAAX", sp.triu(M).tocoo())):
        gcj = [[int(labels[c // 3]), int(c % 3 + 1)] for c in A.col]
        gci = [[int(labels[r // 3]), int(r % 3 + 1)] for r in A.row]
        model.add_dmig(name, 6, 2, 2, 0, 0, GCj=gcj, GCi=gci, Real=list(map(float, A.data)))
    path = folder / "block.bdf"
    model.write_bdf(str(path), size=field_width, is_double=True)
    return fe, path


def test_nastran_deck_gives_the_abaqus_blocks_frequencies(tmp_path):
    """The same K and M through a BDF and its DMIG cards: the imported frequencies equal the
    Abaqus import's within what rounding every entry to 11 digits allows (ε = 5e-12 moves an
    eigenvalue by at most ε λ_max, up to ~1e-7 of the first ones here: 1e-7), and the mass is
    11 600 kg."""
    pytest.importorskip("pyNastran")
    fe, path = nastran_block(tmp_path)
    body = {"name": "block", "fe_model": {"format": "nastran", "bdf": path.name},
            "reduction": {"method": "free-free", "modes": 6}}
    nas = imported(body, tmp_path)
    assert nas.M_s.sum() == pytest.approx(MASS, rel=1e-10) and nas.order == 2
    lam = lowest_eigenvalues(nas.K, sp.kron(nas.M_s, sp.identity(3), format="csr"))
    # rigid modes at the 11 digits' round-off of K: ~1e-11 of its largest eigenvalue, 1e-8 of the first elastic
    assert np.all(np.abs(lam[:6]) <= 1e-6 * lam[6]), lam[:7]
    f_abq = elastic_hz(lowest_eigenvalues(fe.K, sp.kron(fe.M_s, sp.identity(3), format="csr")))
    f_nas = np.sqrt(lam[6:]) / (2 * np.pi)
    assert np.allclose(f_nas, f_abq, rtol=1e-7, atol=0), f_nas / f_abq - 1
    body["fe_model"]["stiffness_dmig"] = "K2GG"
    with pytest.raises(InputError, match=r"fe_model.stiffness_dmig = 'K2GG': no DMIG of that name.*KAAX, MAAX"):
        imported(body, tmp_path)


# --- Nastran: the BDF's GRIDs and elements, K and M in an OP4 file written by pyNastran -----------

def op4_block(folder, layout: str):
    """The Abaqus C3D10 block's deck (nastran_block) and its K and M as an ASCII OP4 file written
    by pyNastran (sparse columns, 17 significant digits: E23.16): layout "a", 3 rows per GRID
    (an a-set without rotations), or "g", 6 rows per GRID with empty rotation rows (KGG, MGG as
    OUTPUT4 writes them). pyNastran 1.4.1 writes no usable binary OP4 (its dense binary writer
    packs one value too many per column, struct.error), so the binary form is not tested here."""
    from pyNastran.op4.op4 import OP4

    fe, bdf = nastran_block(folder)
    M = sp.kron(fe.M_s, sp.identity(3), format="csr")
    if layout == "g":
        n = len(fe.nodes)
        g = (np.arange(3 * n) // 3) * 6 + np.arange(3 * n) % 3            # translation rows of the g-set
        P = sp.csr_matrix((np.ones(3 * n), (g, np.arange(3 * n))), shape=(6 * n, 3 * n))
        mats = {"KGG": (6, (P @ fe.K @ P.T).tocoo()), "MGG": (6, (P @ M @ P.T).tocoo())}
    else:
        mats = {"KAA": (6, fe.K.tocoo()), "MAA": (6, M.tocoo())}
    path = folder / f"block_{layout}.op4"
    OP4(debug=False).write_op4(str(path), mats, is_binary=False, precision="double")
    return fe, bdf, path


@pytest.mark.parametrize("layout", ["a", "g"])
def test_nastran_op4_gives_the_abaqus_blocks_matrices_and_frequencies(tmp_path, layout):
    """K and M through an OP4 file: 17 significant digits give back every float64 exactly (17
    digits round-trip an IEEE double), so the imported K and M equal the Abaqus import's bit
    for bit, and the frequencies agree to the eigensolver's own tolerance (1e-10, as above),
    far inside the DMIG route's 1e-7 (11 digits); the mass is 11 600 kg."""
    pytest.importorskip("pyNastran")
    fe, bdf, op4 = op4_block(tmp_path, layout)
    names = {"stiffness_op4": "KGG", "mass_op4": "MGG"} if layout == "g" else {}
    body = {"name": "block", "fe_model": {"format": "nastran", "bdf": bdf.name, "op4": op4.name, **names},
            "reduction": {"method": "free-free", "modes": 6}}
    nas = imported(body, tmp_path)
    assert nas.order == 2 and len(nas.nodes) == len(fe.nodes)
    assert nas.M_s.sum() == pytest.approx(MASS, rel=1e-12)
    assert abs(nas.K - fe.K).max() == 0 and abs(nas.M_s - fe.M_s).max() == 0
    f_abq = elastic_hz(lowest_eigenvalues(fe.K, sp.kron(fe.M_s, sp.identity(3), format="csr")))
    f_op4 = elastic_hz(lowest_eigenvalues(nas.K, sp.kron(nas.M_s, sp.identity(3), format="csr")))
    assert np.allclose(f_op4, f_abq, rtol=1e-10, atol=0), f_op4 / f_abq - 1


def test_nastran_op4_unknown_matrix_is_one_line_exit_2(tmp_path):
    """A matrix name the OP4 file does not hold: one line naming the field, the name and the
    matrices present (exit 2 from the CLI)."""
    pytest.importorskip("pyNastran")
    _, bdf, op4 = op4_block(tmp_path, "a")
    body = {"name": "block", "fe_model": {"format": "nastran", "bdf": bdf.name, "op4": op4.name,
                                          "stiffness_op4": "KGG"}}
    with pytest.raises(InputError, match=r"fe_model.stiffness_op4 = 'KGG': no matrix of that name in .*block_a.op4; "
                                         r"allowed: KAA, MAA"):
        imported(body, tmp_path)
    (tmp_path / "s.toml").write_text('[[bodies]]\nname = "block"\n[bodies.fe_model]\nformat = "nastran"\n'
                                     f'bdf = "{bdf.name}"\nop4 = "{op4.name}"\nmass_op4 = "MGG"\n')
    p = run_ffrf("preprocess", "s.toml", "--body", "block", "--quiet", cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "mass_op4 = 'MGG'" in lines[0] and "KAA, MAA" in lines[0], p.stderr
    body["fe_model"]["stiffness_dmig"] = "KAAX"
    with pytest.raises(InputError, match=r"stiffness_dmig = 'KAAX': names a DMIG card, but op4 is given"):
        imported(body, tmp_path)


def test_preprocess_of_an_import_names_its_own_elements(tmp_path):
    """The rotor is 48 ANSYS Hex8 (C3D8); its cells are 6 drawing tetrahedra each. Its summary
    had said "288 cells P1"; it names the elements the export holds, a meshed body its
    tetrahedra."""
    for f in DATA.glob("rotorAnsys*"):
        shutil.copy(f, tmp_path / f.name)
    fe = ansys_rotor()["fe_model"]
    (tmp_path / "rotor.toml").write_text("[[bodies]]\nname = \"rotor\"\nreduction = { method = \"free-free\", "
                                         "modes = 4 }\n[bodies.fe_model]\n" + "".join(f'{k} = "{v}"\n' for k, v in fe.items()))
    p = run_ffrf("preprocess", "rotor.toml", "--body", "rotor", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("body rotor: 48 C3D8, ") and "P1" not in p.stdout, p.stdout
    s = json.loads(run_ffrf("preprocess", "rotor.toml", "--body", "rotor", "--json", "--quiet", cwd=tmp_path).stdout)
    assert s["elements"] == {"C3D8": 48} and s["cells"] == 6 * 48
