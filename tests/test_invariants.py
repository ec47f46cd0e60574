"""Reduced invariants (docs/theory.md section 3) against closed-form box mass properties, the FE
body's mass properties, and a direct projection with the nine shape integrals S_kl; the
deformed moments S(q), J(q) and M_qq as the solver's kernels compute them from the packed
invariants (kernels/bodies.py _body3_moments, kernels/core.py pack_body) against the moments
of the moved nodes."""
import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from conftest import scene_dict, solid_body
from contracts.errors import InputError
from contracts.scene import scene_from_dict
from preprocess import build_body_model
from preprocess.mass_properties import mass_properties
from preprocess.shape_integrals import S_bar, S_kl, vector_mass
from multibody.kernels import COMPILED, pack_body
from multibody.kernels.bodies import _body3_moments
from multibody.kernels.core import _body_record
from reduce.invariants import invariants

def _kernel(bf, m, q):
    """S(q), J(q) and M_qq of the packed record bf, as the solver reads and computes them."""
    mass, s0, P0, I3, P1, P2q, Mqq, W, K, D, KG = _body_record(bf, 0, m, 3, 3)
    S, B, J = _body3_moments(P0, I3, P1, P2q, s0, q, np.empty((9, m)), np.empty((3, 3)))
    return S, J, Mqq.copy()


if COMPILED:                                 # kernels are compiled to be called by kernels: a wrapper
    from numba import njit
    _kernel = njit(_kernel)


def kernel_terms(inv, q):
    m = inv["I3"].shape[1]
    bf = pack_body(inv["mass"], inv["s0"], inv["P0"], inv["I3"], inv["P1"], inv["P2"], np.zeros((m, m)),
                   np.zeros((m, m)), False)
    S, J, Mqq = _kernel(bf, m, np.asarray(q, float))
    return np.array(S), J, Mqq


def kernel_moments(inv, q):
    """S(q) = ∫ρ u dV and J(q) = tr(P) I − P about the frame origin."""
    return kernel_terms(inv, q)[:2]


def modal_mass(inv):
    return kernel_terms(inv, np.zeros(inv["I3"].shape[1]))[2]


def mass_properties_at(inv, q):
    """mass, centre of mass and inertia about it of the deformed body, from the kernel's S, J:
    J_c = J − m (|c|² I − c cᵀ)."""
    S, J = kernel_moments(inv, q)
    m = inv["mass"]
    c = S / m
    return {"mass": m, "center_of_mass": c, "inertia": J - m * (c @ c * np.eye(3) - np.outer(c, c))}


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


def kuhn_box(sides, origin, N=3, rho=2700.0):
    """A P1 tetrahedral mesh of a box (N³ sub-boxes, 6 Kuhn tets each) and its exact scalar
    consistent mass M_s, element by element: M_e = ρ V_e / 20 (1 + δ_ij). No dolfinx."""
    g = np.stack(np.meshgrid(*[np.linspace(0, 1, N + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    X = origin + g * sides
    idx = np.arange((N + 1) ** 3).reshape(N + 1, N + 1, N + 1)
    corners = np.array([[(b >> 0) & 1, (b >> 1) & 1, (b >> 2) & 1] for b in range(8)])
    paths = [(0, 1, 3, 7), (0, 1, 5, 7), (0, 2, 3, 7), (0, 2, 6, 7), (0, 4, 5, 7), (0, 4, 6, 7)]
    cells = []
    for i, j, k in np.ndindex(N, N, N):
        node = [idx[i + c[0], j + c[1], k + c[2]] for c in corners]
        cells += [[node[p] for p in path] for path in paths]
    cells = np.array(cells)
    e = X[cells]
    vol = np.abs(np.linalg.det(e[:, 1:] - e[:, :1])) / 6
    Me = rho * vol[:, None, None] / 20 * (np.ones((4, 4)) + np.eye(4))
    rows = np.repeat(cells, 4, axis=1).ravel()
    cols = np.tile(cells, (1, 4)).ravel()
    M_s = sp.csr_matrix((Me.ravel(), (rows, cols)), shape=(len(X),) * 2)
    return X, cells, M_s


def m_orthonormal(M, V):
    """Columns of V made M-orthonormal with a dense Cholesky of Vᵀ M V."""
    L = la.cholesky(V.T @ (M @ V), lower=True)
    return la.solve_triangular(L, V.T, lower=True).T


@pytest.fixture(scope="module")
def toy():
    sides, origin, rho = np.array([0.4, 0.2, 0.1]), np.array([0.3, -0.2, 0.1]), 2700.0
    X, cells, M_s = kuhn_box(sides, origin, rho=rho)
    rng = np.random.default_rng(3)
    Phi = m_orthonormal(vector_mass(M_s), rng.standard_normal((3 * len(X), 5)))
    return X, M_s, Phi, sides, origin, rho


@pytest.fixture(scope="module")
def bar():
    body = build_body_model(scene_from_dict(scene_dict(solid_body(size=0.05, order=2))), "bar")
    vals, Phi = spla.eigsh(body.K, M=body.M, sigma=-1.0, k=10)          # 6 rigid + 4 elastic
    return body, Phi


def check_against_shape_integrals(M_s, X, Phi, inv):
    # Relative to the whole tensor: some (k, l) blocks vanish by symmetry (round-off only).
    xbar = X.ravel()                                   # interleaved node coordinates
    direct = {"P0": np.zeros((3, 3)), "P1": np.zeros_like(inv["P1"]), "P2": np.zeros_like(inv["P2"])}
    for k in range(3):
        for l in range(3):
            S = S_kl(M_s, k, l)
            direct["P2"][k, l] = Phi.T @ (S @ Phi)
            direct["P1"][k, l] = xbar @ (S @ Phi)
            direct["P0"][k, l] = xbar @ (S @ xbar)
    for key in ("P0", "P1", "P2"):
        assert rel(inv[key], direct[key]) < 1e-12, key
    assert rel(inv["I3"], S_bar(M_s) @ Phi) < 1e-12


def check_structure(M_s, Phi, inv):
    P2 = inv["P2"]
    for k in range(3):
        for l in range(3):
            assert np.array_equal(P2[k, l], P2[l, k].T)
    assert rel(modal_mass(inv), Phi.T @ (vector_mass(M_s) @ Phi)) < 1e-12
    assert np.array_equal(inv["P0"], inv["P0"].T)


def test_toy_box_closed_form(toy):
    # P1 tets interpolate x exactly and M_e is exact, so the box's mass properties are exact.
    X, M_s, Phi, (a, b, c), origin, rho = toy
    inv = invariants(M_s, X, Phi)
    m = rho * a * b * c
    mp = mass_properties_at(inv, np.zeros(Phi.shape[1]))
    assert abs(inv["mass"] - m) < 1e-12 * m
    assert rel(mp["center_of_mass"], origin + 0.5 * np.array([a, b, c])) < 1e-12
    J = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert rel(mp["inertia"], J) < 1e-10
    assert inv["I3"].shape == (3, 5) and inv["P1"].shape == (3, 3, 5) and inv["P2"].shape == (3, 3, 5, 5)


def test_toy_against_shape_integrals(toy):
    X, M_s, Phi, *_ = toy
    inv = invariants(M_s, X, Phi)
    check_against_shape_integrals(M_s, X, Phi, inv)
    check_structure(M_s, Phi, inv)
    assert rel(modal_mass(inv), np.eye(5)) < 1e-12          # Φ was M-orthonormalised


def test_toy_deformed_moments_are_exact(toy):
    # S(q), P(q) are exact polynomials in q: compare with the moments of the moved nodes.
    X, M_s, Phi, *_ = toy
    inv = invariants(M_s, X, Phi)
    q = np.random.default_rng(4).standard_normal(5) * 0.01
    Xq = X + (Phi @ q).reshape(-1, 3)
    S, J = kernel_moments(inv, q)
    P = Xq.T @ (M_s @ Xq)
    assert rel(S, Xq.T @ (M_s @ np.ones(len(X)))) < 1e-12
    assert rel(J, np.trace(P) * np.eye(3) - P) < 1e-12
    mp = mass_properties(M_s, Xq)
    assert rel(mass_properties_at(inv, q)["inertia"], mp["inertia"]) < 1e-10


def test_rigid_body_modes(toy):
    # A unit translation in y and an infinitesimal rotation ω × x as "modes".
    X, M_s, _, *_ = toy
    w = np.array([0.2, -0.5, 0.7])
    Phi = np.stack([np.tile([0.0, 1.0, 0.0], len(X)), np.cross(w, X).ravel()], axis=1)
    inv = invariants(M_s, X, Phi)
    assert rel(inv["I3"][:, 0], [0.0, inv["mass"], 0.0]) < 1e-12
    assert rel(inv["I3"][:, 1], np.cross(w, inv["s0"])) < 1e-12
    assert rel(inv["P1"][:, :, 0], np.outer(inv["s0"], [0.0, 1.0, 0.0])) < 1e-12


def test_fe_body_mass_properties(bar):
    body, Phi = bar
    inv = invariants(body.M_s, body.nodes, Phi)
    ref = body.mass_properties()
    mp = mass_properties_at(inv, np.zeros(Phi.shape[1]))
    assert abs(inv["mass"] - ref["mass"]) < 1e-10 * ref["mass"]
    size = np.ptp(body.nodes, axis=0).max()            # the box is centred (c ≈ 0): relative to its size
    assert np.linalg.norm(inv["s0"] / inv["mass"] - ref["center_of_mass"]) < 1e-10 * size
    assert np.linalg.norm(mp["center_of_mass"] - ref["center_of_mass"]) < 1e-10 * size
    assert rel(mp["inertia"], ref["inertia"]) < 1e-10
    # box 1 x 0.1 x 0.05 centred at the origin: m/12 (b² + c²) etc. (exact for P2 tets)
    m, (a, b, c) = 7850.0 * 0.005, (1.0, 0.1, 0.05)
    assert abs(inv["mass"] - m) < 1e-10 * m
    assert rel(mp["inertia"], m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])) < 1e-10


def test_fe_body_against_shape_integrals(bar):
    body, Phi = bar
    inv = invariants(body.M_s, body.nodes, Phi)
    check_against_shape_integrals(body.M_s, body.nodes, Phi, inv)
    check_structure(body.M_s, Phi, inv)
    assert rel(modal_mass(inv), np.eye(Phi.shape[1])) < 1e-8        # eigsh returns M-orthonormal modes


def test_bad_shapes_are_refused(toy):
    X, M_s, Phi, *_ = toy
    with pytest.raises(InputError, match="Phi shape"):
        invariants(M_s, X, Phi[:-1])
    with pytest.raises(InputError, match="X shape"):
        invariants(M_s, X[:, :2], Phi)
    with pytest.raises(InputError, match="M_s shape"):
        invariants(M_s[:-1, :-1], X, Phi)
