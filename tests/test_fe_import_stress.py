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
from preprocess.fe_assembly import lame
from preprocess.fe_file import rigid_motions
from preprocess.fe_import.elastic import isotropic_C, round_off, strain_states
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
