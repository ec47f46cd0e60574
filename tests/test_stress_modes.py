"""Nodal stress modes on real P1/P2 meshes: patch test (uniform strain), rigid rotation,
exact linear strain of a quadratic field on P2, per-cell materials (also FEBody.cell_lame), curved
P2 cells; von Mises. The reference element itself: tests/test_p2_tetrahedron.py."""
import numpy as np
import pytest

from conftest import scene_dict, solid_body
from contracts.errors import InputError
from contracts.p2_tetrahedron import EDGES as TET10_EDGES
from contracts.scene import scene_from_dict
from preprocess import VOIGT, build_body_model
from contracts.isotropic import lame
from multibody.stress import von_mises
from reduce.stress_modes import nodal_stress_modes

E, NU = 2.1e11, 0.3
LAM, MU = lame(E, NU)


def build(order, geometry=None, size=0.05):
    body = build_body_model(scene_from_dict(scene_dict(solid_body(size=size, order=order, geometry=geometry))),
                            "bar")
    lam, mu = np.zeros(len(body.cells)), np.zeros(len(body.cells))
    for region, tag in body.regions.items():
        mat = body.materials[region]
        lam[body.cell_regions == tag], mu[body.cell_regions == tag] = lame(mat["E"], mat["nu"])
    assert np.array_equal(body.cell_lame, np.column_stack([lam, mu]))     # what reduce passes
    return body, lam, mu


@pytest.fixture(scope="module", params=[1, 2], ids=["P1", "P2"])
def bar(request):
    return build(request.param)


@pytest.fixture(scope="module")
def cylinder():
    return build(2, {"cylinder": {"radius": 0.03, "length": 0.1, "axis": "z"}}, size=0.015)


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


def voigt(S):
    return np.array([S[a, b] for a, b in VOIGT])


def hooke(eps, lam=LAM, mu=MU):
    return 2 * mu * eps + lam * np.trace(eps) * np.eye(3)


def field(X, f):
    """Interleaved dof vector of the displacement u_i = f(x_i)."""
    return np.array([f(x) for x in X]).ravel()


def test_patch_uniform_strain(bar):
    body, lam, mu = bar
    rng = np.random.default_rng(1)
    A, b = rng.standard_normal((3, 3)), rng.standard_normal(3)
    Phi = np.column_stack([field(body.nodes, lambda x: A @ x + b), field(body.nodes, lambda x: 2 * A @ x)])
    s = nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi)
    assert s.shape == (2, len(body.nodes), 6)
    expected = voigt(hooke(0.5 * (A + A.T)))
    assert rel(s[0], np.broadcast_to(expected, s[0].shape)) < 1e-10
    assert rel(s[1], np.broadcast_to(2 * expected, s[1].shape)) < 1e-10


def test_rigid_rotation_is_stress_free(bar):
    body, lam, mu = bar
    w, t = np.array([0.3, -1.1, 0.6]), np.array([0.1, 0.2, -0.3])
    Phi = field(body.nodes, lambda x: np.cross(w, x) + t)[:, None]
    s = nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi)
    unit = np.linalg.norm(voigt(hooke(np.diag([1.0, 0.0, 0.0]))))       # stress of a unit strain
    assert np.abs(s).max() < 1e-10 * unit * np.linalg.norm(w)


def test_quadratic_field_gives_exact_linear_strain():
    body, lam, mu = build(2)
    Q = np.random.default_rng(2).standard_normal((3, 3, 3))              # u_a = Q[a,b,c] x_b x_c
    Phi = field(body.nodes, lambda x: np.einsum("abc,b,c->a", Q, x, x))[:, None]
    s = nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi)[0]
    grad = np.einsum("abc,nc->nab", Q + Q.transpose(0, 2, 1), body.nodes)   # ∂u_a/∂x_b at the nodes
    eps = 0.5 * (grad + grad.transpose(0, 2, 1))
    expected = np.array([voigt(hooke(e)) for e in eps])
    assert rel(s, expected) < 1e-10


def test_per_cell_materials_are_averaged(bar):
    body, _, _ = bar
    rng = np.random.default_rng(5)
    lam, mu = LAM * rng.uniform(0.5, 2.0, len(body.cells)), MU * rng.uniform(0.5, 2.0, len(body.cells))
    A = rng.standard_normal((3, 3))
    eps = 0.5 * (A + A.T)
    s = nodal_stress_modes(body.nodes, body.cells, lam, mu, field(body.nodes, lambda x: A @ x)[:, None])[0]
    per_cell = np.array([voigt(hooke(eps, l, m)) for l, m in zip(lam, mu)])        # (c, 6)
    total, count = np.zeros((len(body.nodes), 6)), np.zeros(len(body.nodes))
    for j in range(body.cells.shape[1]):
        np.add.at(total, body.cells[:, j], per_cell)
        np.add.at(count, body.cells[:, j], 1.0)
    assert rel(s, total / count[:, None]) < 1e-10


def test_curved_p2_cells_patch(cylinder):
    body, lam, mu = cylinder
    X, cells = body.nodes, body.cells
    mid = np.stack([0.5 * (X[cells[:, a]] + X[cells[:, b]]) for a, b in TET10_EDGES], axis=1)
    bow = np.linalg.norm(X[cells[:, 4:]] - mid, axis=2).max()
    assert bow > 1e-5                                                    # some cells really are curved
    A = np.random.default_rng(7).standard_normal((3, 3))
    s = nodal_stress_modes(X, cells, lam, mu, field(X, lambda x: A @ x)[:, None])[0]
    assert rel(s, np.broadcast_to(voigt(hooke(0.5 * (A + A.T))), s.shape)) < 1e-10


def test_each_mode_as_if_alone(bar):
    """The modes are shared out over threads: a mode's stresses do not depend on the others."""
    body, lam, mu = bar
    Phi = np.random.default_rng(8).standard_normal((3 * len(body.nodes), 5))
    together = nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi)
    for k in range(Phi.shape[1]):
        assert rel(together[k], nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi[:, [k]])[0]) < 1e-14


def test_bad_input_is_refused(bar):
    body, lam, mu = bar
    Phi = np.zeros((3 * len(body.nodes), 1))
    with pytest.raises(InputError, match="Phi shape"):
        nodal_stress_modes(body.nodes, body.cells, lam, mu, Phi[:-1])
    with pytest.raises(InputError, match="cells shape"):
        nodal_stress_modes(body.nodes, body.cells[:, :3], lam, mu, Phi)
    with pytest.raises(InputError, match="lam_cell shape"):
        nodal_stress_modes(body.nodes, body.cells, lam[:-1], mu, Phi)
    flat = body.nodes.copy()
    flat[:, 2] = 0.0
    with pytest.raises(InputError, match="degenerate"):
        nodal_stress_modes(flat, body.cells, lam, mu, Phi)


def test_von_mises():
    for sxx in (3.0e6, -2.5e8):
        assert von_mises([sxx, 0, 0, 0, 0, 0]) == pytest.approx(abs(sxx), rel=1e-15)
    for k in (3, 4, 5):
        s = np.zeros(6)
        s[k] = -4.0e7
        assert von_mises(s) == pytest.approx(np.sqrt(3) * 4.0e7, rel=1e-15)
    assert von_mises([5.0, 5.0, 5.0, 0, 0, 0]) == 0.0                   # hydrostatic
    many = np.random.default_rng(9).standard_normal((4, 7, 6))
    assert von_mises(many).shape == (4, 7)
    with pytest.raises(InputError):
        von_mises(np.zeros((3, 5)))
