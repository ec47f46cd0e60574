"""Shape integrals of the M_s route (docs/theory.md section 3) against direct dolfinx assembly,
and the structure of K (rigid-body null space, symmetry)."""
import numpy as np
import pytest
import scipy.sparse as sp
import ufl
from dolfinx import fem
from mpi4py import MPI

from conftest import run_json, scene_dict, solid_body
from contracts.scene import scene_from_dict
from preprocess import fe_assembly, read_fe_body
from preprocess.body_model import discretise
from preprocess.mass_properties import mass_properties
from contracts.parallel import gather_csr
from preprocess.shape_integrals import S_bar, S_kl, nodal_masses, vector_mass

# A curved (cylinder) P2 body: the isoparametric geometry makes the M_s route exact there too.
CYL = solid_body(geometry={"cylinder": {"radius": 0.03, "length": 0.2, "axis": "y"}}, size=0.02, order=2)


@pytest.fixture(scope="module")
def model():
    scene = scene_from_dict(scene_dict(CYL))
    d = discretise(scene, "bar", MPI.COMM_SELF)
    M_s = gather_csr(MPI.COMM_SELF, fe_assembly.scalar_mass(d.V_s, d.rho))
    K = gather_csr(MPI.COMM_SELF, fe_assembly.stiffness(d.V, d.lam, d.mu))
    X = d.V_s.tabulate_dof_coordinates()
    return d, M_s, K, X


def direct(d, a):
    A = fem.petsc.assemble_matrix(fem.form(a))
    A.assemble()
    return gather_csr(MPI.COMM_SELF, A)


def rel(A, B):
    return sp.linalg.norm(A - B) / sp.linalg.norm(B)


def test_S_ff_equals_vector_mass(model):
    # S_ff = M_s ⊗ I3 = ∫ρ N^T N dV: the same integrand, so round-off only (1e-13).
    d, M_s, _, _ = model
    u, v = ufl.TrialFunction(d.V), ufl.TestFunction(d.V)
    M_direct = direct(d, d.rho * ufl.inner(u, v) * ufl.dx)
    assert rel(vector_mass(M_s), M_direct) < 1e-13
    assert rel(sum(S_kl(M_s, k, k) for k in range(3)), M_direct) < 1e-13


@pytest.mark.parametrize("k,l", [(0, 0), (0, 1), (1, 2), (2, 0), (2, 2)])
def test_S_kl_direct(model, k, l):
    d, M_s, _, _ = model
    u, v = ufl.TrialFunction(d.V), ufl.TestFunction(d.V)
    # A[i, j] = ∫ρ N_i,k N_j,l: test function (row) component k, trial (column) component l
    A = direct(d, d.rho * v[k] * u[l] * ufl.dx)
    assert rel(S_kl(M_s, k, l), A) < 1e-13
    assert rel(S_kl(M_s, k, l), S_kl(M_s, l, k).T) < 1e-15


def test_S_bar_rigid_translation(model):
    d, M_s, _, X = model
    m = nodal_masses(M_s).sum()
    t = np.array([0.3, -1.2, 2.0])
    assert S_bar(M_s) @ np.tile(t, len(X)) == pytest.approx(m * t, rel=1e-13)


def test_M_s_route_matches_direct_mass_integrals(model):
    # m, ∫ρx dV and ∫ρ x_k x_l dV assembled directly as scalars, on curved P2 cells.
    d, M_s, _, X = model
    x = ufl.SpatialCoordinate(d.mesh)
    scalar = lambda f: fem.assemble_scalar(fem.form(f * ufl.dx))  # noqa: E731
    m = scalar(d.rho)
    s = np.array([scalar(d.rho * x[k]) for k in range(3)])
    P = np.array([[scalar(d.rho * x[k] * x[l]) for l in range(3)] for k in range(3)])
    mp = mass_properties(M_s, X)
    c = s / m
    J = np.trace(P - m * np.outer(c, c)) * np.eye(3) - (P - m * np.outer(c, c))
    assert mp["mass"] == pytest.approx(m, rel=1e-12)
    assert np.abs(mp["center_of_mass"] - c).max() < 1e-12 * 0.2
    assert np.abs(mp["inertia"] - J).max() < 1e-11 * np.abs(J).max()


def rigid_modes(X):
    """Six rigid-body displacement fields (3n x 6): translations and small rotations ω × x."""
    n = len(X)
    R = np.zeros((3 * n, 6))
    for k in range(3):
        R[k::3, k] = 1.0
    for k in range(3):
        w = np.zeros(3)
        w[k] = 1.0
        R[:, 3 + k] = np.cross(w, X).ravel()
    return R


def test_rigid_body_modes_in_null_space_of_K(model):
    # A linear-elastic K maps exact rigid motions to zero force; P2 interpolates them exactly.
    _, _, K, X = model
    R = rigid_modes(X)
    normK = abs(K).sum(axis=1).max()   # ||K||_inf
    for j in range(6):
        r = R[:, j]
        assert np.abs(K @ r).max() / (normK * np.abs(r).max()) < 1e-10


def test_K_symmetric_positive_semidefinite(model):
    _, _, K, X = model
    assert rel(K, K.T) < 1e-14
    rng = np.random.default_rng(0)
    q = rng.standard_normal(K.shape[0])
    assert q @ (K @ q) > 0


def test_small_meshes_are_reproducible(tmp_path):
    # Below the HXT threshold, mesh.algorithm = "auto" meshes with gmsh's Delaunay, which is
    # deterministic from one run of the command to the next (HXT is not): same nodes, same K.
    scene = tmp_path / "s.toml"
    scene.write_text('[[bodies]]\nname = "bar"\ngeometry = { cylinder = { radius = 0.03, length = 0.2 } }\n'
                     'material = { E = 2.1e11, nu = 0.3, rho = 7850.0 }\nmesh = { size = 0.02 }\n')
    bodies = []
    for run in ("a", "b"):
        run_json("preprocess", scene, "--body", "bar", "-o", tmp_path / f"{run}.fe.h5")
        bodies.append(read_fe_body(tmp_path / f"{run}.fe.h5"))
    assert np.array_equal(bodies[0].nodes, bodies[1].nodes)
    assert rel(bodies[0].K, bodies[1].K) == 0.0
