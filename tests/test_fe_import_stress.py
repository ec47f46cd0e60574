"""Stresses and geometric stiffness of imported bodies (preprocess/fe_import/elastic.py,
preprocess/element_integrals.py): on Abaqus's block (tests/data/interop/README.md) and on
columns CalculiX writes, checked against exact elasticity solutions, Euler's buckling load,
CalculiX's own *BUCKLE and ffrf's own P2 route."""
import io
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from conftest import ROOT
from contracts.errors import InputError
from contracts.progress import Progress
from contracts.scene import scene_from_dict
from preprocess import element_integrals
from preprocess.elements import element_of, hex8, hex20
from contracts.isotropic import lame
from preprocess.fe_file import rigid_motions
from preprocess.fe_file import strain_states
from preprocess.fe_import.elastic import isotropic_C, round_off
from reduce.stress_modes import element_stress_modes

DATA = ROOT / "tests" / "data" / "interop"
E, NU = 2e11, 0.3                       # the decks' material "steel"
LAM, MU = lame(E, NU)
KINDS = ("C3D4", "C3D10", "C3D20")
EPS = np.finfo(float).eps


def abaqus_body(kind, **fe):
    return {"name": "block", "fe_model": {"format": "abaqus", "inp": f"block{kind}.inp", "mass": f"block{kind}_MASS1.mtx",
                                          "stiffness": f"block{kind}_STIF1.mtx", **fe},
            "reduction": {"method": "free-free", "modes": 6}}


def imported(body, base=DATA, progress=None):
    from preprocess.fe_import import import_body_model
    return import_body_model(scene_from_dict({"bodies": [body]}, base_dir=base), body["name"], progress)


def consistent_loads(X, elements, sigma):
    """f = Σ_e ∫ Bᵀ σ(x) dV (3n,) of a stress field σ(x) (p, 3) -> (p, 3, 3): for a
    divergence-free σ the consistent nodal loads of its boundary tractions σ n (divergence
    theorem), by the elements' stiffness rules (exact for linear σ on affine cells)."""
    f = np.zeros((len(X), 3))
    for cells in elements.values():
        el = element_of(cells)
        points, weights = el.stiffness_rule()
        g, det = element_integrals.reference_jacobian(X[cells], el.gradients(points))
        x = np.einsum("pj,cja->cpa", el.shape(points), X[cells])
        s = sigma(x.reshape(-1, 3)).reshape(*x.shape[:2], 3, 3)
        fe = np.einsum("cp,cpjb,cpab->cja", det * weights, g, s)
        np.add.at(f, cells, fe)
    return f.ravel()


def free_free_solve(K, f, X):
    """u with K u = f for self-equilibrated f, rigid motions removed (K + α R Rᵀ, R orthonormal
    rigid motions, α = max |K|), and the 2-norm condition number of that matrix."""
    R, _ = np.linalg.qr(rigid_motions(X))
    A = K.toarray() + np.abs(K.data).max() * R @ R.T
    w = la.eigvalsh(A)
    return np.linalg.solve(A, f), w[-1] / w[0]


# --- the material: from the deck, declared, identified, refused ------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_the_decks_material_is_confirmed_by_K(kind):
    """The deck's *ELASTIC (2e11, 0.3) passes K's patch test and K equals the elements' own K."""
    fe = imported(abaqus_body(kind))
    assert fe.elastic["E"] == E and fe.elastic["nu"] == NU
    assert fe.stress_note.startswith(f"stresses from the {kind} elements, material of the deck")


def test_a_declared_wrong_material_is_refused_in_one_line():
    """E x 2: the patch test's C is twice K's, far beyond K's round-off (1e-13): one line naming
    the field, the value and what K implies."""
    with pytest.raises(InputError) as e:
        imported(abaqus_body("C3D20", material={"E": 2 * E, "nu": NU}))
    text = str(e.value)
    assert "\n" not in text and text.startswith("bodies.block.fe_model.material = ")
    assert "'E': 400000000000.0" in text and "implies E = 2e+11 Pa, nu = 0.3" in text
    assert "a damaged stiffness file or moved nodes fail this test too" in text    # not only the material


def test_without_a_material_K_identifies_it(tmp_path):
    """The deck without its *ELASTIC lines: (λ, μ) fitted to K's patch-test C reproduce it
    within K's round-off, so the note says 'identified from K', and E, ν are the deck's to the
    patch test's round-off (|ΔC| <= rel max|K| |U|ᵀ P |U| / V: measured below 1e-13)."""
    text = (DATA / "blockC3D10.inp").read_text()
    head, _, tail = text.partition("*Elastic")
    (tmp_path / "blockC3D10.inp").write_text(head + tail.split("\n", 2)[2])
    for name in ("MASS1", "STIF1"):
        shutil.copy(DATA / f"blockC3D10_{name}.mtx", tmp_path)
    fe = imported(abaqus_body("C3D10"), tmp_path)
    assert "identified from K" in fe.stress_note
    assert fe.elastic["E"] == pytest.approx(E, rel=1e-12) and fe.elastic["nu"] == pytest.approx(NU, rel=1e-12)


# --- stresses of the imported K -------------------------------------------------------------

def _tolerance(fe, cond):
    """Relative error of a static solution's stresses: K's round-off (printed digits and sums)
    amplified by the condition number of the (rigid-motion-regularised) K."""
    return cond * round_off(fe.K, fe.elements)


@pytest.mark.parametrize("kind", KINDS)
def test_uniform_strain_gives_hookes_stress_at_every_node(kind):
    """u = ε x for the six unit strains: every element represents it, so the nodal stress is
    C ε at every node. Round-off: σ = Σ_j C g_j u_j sums nn terms of size |C| |x| / h (|x| <=
    the block's half-diagonal, h its smallest element edge)."""
    fe = imported(abaqus_body(kind))
    S = element_stress_modes(fe.nodes, fe.elements, LAM, MU, strain_states(fe.nodes))     # (6, n, 6)
    C = isotropic_C(LAM, MU)
    cells = next(iter(fe.elements.values()))
    h = np.linalg.norm(fe.nodes[cells[:, 1]] - fe.nodes[cells[:, 0]], axis=1).min()
    r = np.linalg.norm(fe.nodes - fe.nodes.mean(0), axis=1).max()
    tol = cells.shape[1] * EPS * C.max() * r / h * 8
    assert np.abs(S - C.T[:, None, :]).max() <= tol


@pytest.mark.parametrize("kind", KINDS)
def test_the_imported_K_under_uniform_tension_gives_P_over_A(kind):
    """The block (4 x 1 x 1 m) pulled along x by σ_xx = s on its end faces (consistent loads,
    free-free): the exact solution is linear, which every element holds, so K u = f returns
    it and the nodal stresses are σ_xx = P / A = s, the rest 0, to K's round-off times its
    condition number."""
    fe = imported(abaqus_body(kind))
    s = 1e6
    f = consistent_loads(fe.nodes, fe.elements, lambda x: np.broadcast_to(np.diag([s, 0, 0]), (len(x), 3, 3)))
    u, cond = free_free_solve(fe.K, f, fe.nodes)
    S = element_stress_modes(fe.nodes, fe.elements, LAM, MU, u[:, None])[0]
    want = np.zeros(6)
    want[0] = s
    assert np.abs(S - want).max() <= _tolerance(fe, cond) * s, (np.abs(S - want).max() / s, _tolerance(fe, cond))


def _edge_defect(fe):
    """max |x_edge node − the edge's midpoint| / the shortest edge, and the edges per element:
    the deck prints coordinates to 9 digits (float32 values such as 3.20000005), so its
    straight-sided elements are affine only to this."""
    cells = next(iter(fe.elements.values()))
    el = element_of(cells)
    corners = 4 if cells.shape[1] == 10 else 8
    edges = [(a, b) for a in range(corners) for b in range(a + 1, corners)
             for k in range(corners, cells.shape[1]) if np.allclose(el.NODES[k], 0.5 * (el.NODES[a] + el.NODES[b]))]
    X = fe.nodes[cells]
    mids = [k for k in range(corners, cells.shape[1])]
    off = max(np.abs(X[:, k] - 0.5 * (X[:, a] + X[:, b])).max() for k, (a, b) in zip(mids, edges))
    h = min(np.linalg.norm(X[:, a] - X[:, b], axis=1).min() for a, b in edges) * 2
    return off / h, len(edges)


@pytest.mark.parametrize("kind", ["C3D10", "C3D20"])
def test_the_imported_K_in_pure_bending_gives_M_c_over_I(kind):
    """Pure bending about z by end tractions σ_xx = −M (y − ½) / I, I = 1/12 m⁴: Saint-Venant's
    exact displacement is quadratic (u = −κ x y, v = κ (x² + ν (y² − z²)) / 2, w = κ ν y z;
    Timoshenko & Goodier §102), held exactly by quadratic elements on affine cells, so the
    imported K returns it and the fibre stress at y = 0, 1 is M c / I (c = ½) at every node
    along the block. Tolerance: K's round-off times its condition number, plus the cells'
    departure from affine: an edge node off its midpoint by δ tilts the map's gradient by up to
    4 δ / h (the edge function 4 L_a L_b has slope 4), for each of the element's e edges:
    4 e δ / h of the stress range."""
    fe = imported(abaqus_body(kind))
    defect, edges = _edge_defect(fe)
    M, I = 1e6, 1.0 / 12.0
    def sigma(x):
        s = np.zeros((len(x), 3, 3))
        s[:, 0, 0] = -M * (x[:, 1] - 0.5) / I
        return s
    u, cond = free_free_solve(fe.K, consistent_loads(fe.nodes, fe.elements, sigma), fe.nodes)
    S = element_stress_modes(fe.nodes, fe.elements, LAM, MU, u[:, None])[0]
    want = np.zeros_like(S)
    want[:, 0] = -M * (fe.nodes[:, 1] - 0.5) / I
    tol = (_tolerance(fe, cond) + 4 * edges * defect) * M * 0.5 / I
    assert np.abs(S - want).max() <= tol, (np.abs(S - want).max() / (M * 0.5 / I), tol / (M * 0.5 / I))
    top = np.isclose(fe.nodes[:, 1], 1.0)
    assert np.allclose(-S[top, 0], M * 0.5 / I, rtol=tol / (M * 0.5 / I), atol=0)


# --- geometric stiffness --------------------------------------------------------------------

def test_c3d10_import_K_G_equals_ffrfs_own_P2_route_on_the_same_mesh():
    """The C3D10 block's cells are dolfinx P2 cells (the import's node order): ffrf's own K_G
    (dolfinx, preprocess.GeometricStiffness, exact quadrature) and the element route's (the
    5-point degree-3 rule, exact on affine cells) of the same stress state, projected on the
    same vectors, agree to the cells' departure from affine (edge nodes off their midpoints by
    δ/h = 6e-8 of the 9-digit coordinates: 4 e δ/h) — both are the same integral."""
    from mpi4py import MPI

    from preprocess import GeometricStiffness
    from preprocess.fe_import import REGION

    fe = imported(abaqus_body("C3D10"))
    own = replace(fe, materials={REGION: {"E": E, "nu": NU, "rho": 2900.0}}, elements={})
    rng = np.random.default_rng(3)
    u = strain_states(fe.nodes) @ rng.standard_normal(6) + 1e-3 * rng.standard_normal(3 * len(fe.nodes))
    Phi = rng.standard_normal((3 * len(fe.nodes), 5))
    k = element_integrals.geometric_stiffness(fe.nodes, fe.elements, LAM, MU, u)
    ours = sum(Phi[a::3].T @ (k @ Phi[a::3]) for a in range(3))
    with GeometricStiffness(own, MPI.COMM_WORLD) as K_G:
        K_G.assemble(u[K_G.dofs])
        theirs = Phi[K_G.dofs[:K_G.n_owned]].T @ K_G.apply(Phi[K_G.dofs[:K_G.n_owned]])
    defect, edges = _edge_defect(fe)
    assert np.abs(ours - theirs).max() <= (4 * edges * defect + 1e-12) * np.abs(theirs).max()


def hex_column(element, n, length, side):
    """*NODE and *ELEMENT lines of a column [0, length] x [0, side]² of n x 2 x 2 hexahedra of
    `element` (hex8 or hex20): nodes on the half-step lattice, each element taking the lattice
    points at its reference nodes."""
    counts = np.array([n, 2, 2])
    step = np.array([length, side, side]) / counts / 2
    cells = []
    for i, j, k in np.ndindex(*counts):
        centre = 2 * np.array([i, j, k]) + 1
        cells.append([tuple(centre + r) for r in element.NODES.astype(int)])
    points = sorted({p for c in cells for p in c})
    label = {p: t + 1 for t, p in enumerate(points)}
    lines = ["*NODE"] + [f"{label[p]}, " + ", ".join(f"{v:.17g}" for v in np.array(p) * step) for p in points]
    lines += [f"*ELEMENT, TYPE={element.NAME}, ELSET=EALL"]
    for e, c in enumerate(cells, start=1):
        ids = [str(label[p]) for p in c]
        lines += [", ".join([str(e)] + ids[:15]) + ",", ", ".join(ids[15:])] if len(ids) > 15 else [", ".join([str(e)] + ids)]
    return "\n".join(lines) + "\n", np.array(points) * step


CCX_E, CCX_NU = 2.1e11, 0.3


def ccx_export(folder, job, mesh):
    deck = mesh + (f"*MATERIAL, NAME=STEEL\n*ELASTIC\n{CCX_E}, {CCX_NU}\n*DENSITY\n7850.\n"
                   "*SOLID SECTION, ELSET=EALL, MATERIAL=STEEL\n*STEP\n*FREQUENCY, SOLVER=MATRIXSTORAGE\n*END STEP\n")
    (folder / f"{job}.inp").write_text(deck)
    p = subprocess.run(["ccx", "-i", job], cwd=folder, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "Job finished" in p.stdout, p.stdout[-500:] + p.stderr


def calculix_body(job, **reduction):
    return {"name": "column", "fe_model": {"format": "calculix", "inp": f"{job}.inp"},
            "reduction": {"method": "free-free", "modes": 6, **reduction}}


needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")


def buckling_load(fe, length):
    """The lowest P of (K + P K_G) φ = 0 with the face x = 0 clamped, K_G of the stress of a unit
    compressive end load (uniform σ_xx = −1/A on x = length, consistent loads, static solve)."""
    X = fe.nodes
    A = np.ptp(X[:, 1]) * np.ptp(X[:, 2])
    free = np.flatnonzero(np.repeat(X[:, 0] > 1e-9 * length, 3))
    end = np.repeat(np.isclose(X[:, 0], length), 3)
    f_all = consistent_loads(X, fe.elements, lambda x: np.broadcast_to(np.diag([-1.0 / A, 0, 0]), (len(x), 3, 3)))
    f = np.where(end, f_all, 0.0)                  # the end face's share: the root's is the support's
    K = fe.K.tocsc()[free][:, free]
    u = np.zeros(3 * len(X))
    u[free] = sla.spsolve(K, f[free])
    k = element_integrals.geometric_stiffness(X, fe.elements, fe.elastic["lambda"], fe.elastic["mu"], u)
    K_G = sp.kron(k, sp.identity(3), format="csc")[free][:, free]
    mu = sla.eigsh(-K_G, k=1, M=K, which="LA", return_eigenvectors=False)[0]      # 1 / P of the first mode
    return 1.0 / mu


@needs_ccx
def test_calculix_c3d20_column_buckles_at_eulers_load(tmp_path):
    """A clamped–free steel column, 2 m of 0.1 m square section, C3D20 from CalculiX: its first
    buckling load from the imported K and the element route's K_G is Euler's π² E I / (4 L²)
    lowered by shear (Timoshenko: P = P_E / (1 + P_E / (κ G A)), κ = 5/6, 1.6e-3 here): within
    that shear term plus the discretisation error, bounded by the change from 8 to 16 elements
    along the column (conforming elements converge from above)."""
    L, b = 2.0, 0.1
    loads = []
    for n in (8, 16):
        mesh, _ = hex_column(hex20, n, L, b)
        ccx_export(tmp_path, f"col{n}", mesh)
        fe = imported(calculix_body(f"col{n}"), tmp_path)
        assert fe.elastic, fe.stress_note
        loads.append(buckling_load(fe, L))
    I, A, G = b**4 / 12, b * b, CCX_E / (2 * (1 + CCX_NU))
    P_E = np.pi**2 * CCX_E * I / (4 * L**2)
    shear = P_E / (5 / 6 * G * A)
    assert abs(loads[1] / P_E - 1) <= shear + abs(loads[0] - loads[1]) / P_E, (loads, P_E, shear)


@needs_ccx
def test_calculix_reduced_integration_has_no_stresses_and_no_stiffening(tmp_path):
    """C3D20R (2 x 2 x 2 points): K is not the fully integrated element's, so stresses are not
    available (the note says so), and geometric stiffening is refused in one line."""
    from reduce import reduce_body
    mesh, _ = hex_column(hex20, 4, 1.0, 0.2)
    ccx_export(tmp_path, "red", mesh.replace("TYPE=C3D20,", "TYPE=C3D20R,"))
    stream = io.StringIO()
    fe = imported(calculix_body("red"), tmp_path, Progress(stream=stream))
    assert fe.elastic == {} and "stresses not available" in fe.stress_note and "stresses not available" in stream.getvalue()
    scene = scene_from_dict({"bodies": [calculix_body("red", geometric_stiffening=True)]}, base_dir=tmp_path)
    with pytest.raises(InputError) as e:
        reduce_body(scene, "column", tmp_path / "c.rom.h5", tmp_path / "build")
    assert str(e.value).startswith("bodies.column.reduction.geometric_stiffening = True: needs the body's stress")
    assert "\n" not in str(e.value)


@needs_ccx
def test_calculix_c3d8_column_passes_the_element_check(tmp_path):
    """C3D8 (2 x 2 x 2 points) from CalculiX: K equals the trilinear element's, so stresses are
    available, and a uniform strain's stress is Hooke's at every node."""
    mesh, _ = hex_column(hex8, 4, 1.0, 0.2)
    ccx_export(tmp_path, "lin", mesh)
    fe = imported(calculix_body("lin"), tmp_path)
    assert fe.elastic["E"] == CCX_E and fe.elastic["nu"] == CCX_NU, fe.stress_note
    lam, mu = lame(CCX_E, CCX_NU)
    S = element_stress_modes(fe.nodes, fe.elements, lam, mu, strain_states(fe.nodes))
    C = isotropic_C(lam, mu)
    assert np.abs(S - C.T[:, None, :]).max() <= 1e-12 * C.max()
