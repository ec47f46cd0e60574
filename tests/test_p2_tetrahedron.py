"""The P1/P2 tetrahedron of contracts.p2_tetrahedron is exact: nodality, partition of unity,
gradients that sum to zero and match the basis, exact reproduction of linear (P1) and quadratic
(P2) fields and their gradients; and it is dolfinx's element (basix: node order and basis)."""
import numpy as np
import pytest

from contracts.p2_tetrahedron import (DOLFINX_TO_VTK_TET10, EDGES, VTK_EDGES, barycentric, basis,
                                      nodes_per_cell, reference_gradients, reference_nodes)

ORDERS = pytest.mark.parametrize("order", [1, 2], ids=["P1", "P2"])


def random_points(p=50, seed=0):
    """Points inside the reference tetrahedron (and a few on its boundary)."""
    L = np.random.default_rng(seed).dirichlet(np.ones(4), size=p)
    return np.vstack([L[:, 1:], reference_nodes(2), [[0.25, 0.25, 0.25]]])


@ORDERS
def test_nodality(order):
    xi = reference_nodes(order)
    assert xi.shape == (nodes_per_cell(order), 3)
    assert np.array_equal(basis(barycentric(xi), order), np.eye(len(xi)))     # N_i(x_j) = δ_ij


@ORDERS
def test_partition_of_unity_and_gradients_sum_to_zero(order):
    xi = random_points()
    assert np.allclose(basis(barycentric(xi), order).sum(axis=-1), 1.0, rtol=0, atol=1e-14)
    assert np.allclose(reference_gradients(order, xi).sum(axis=1), 0.0, rtol=0, atol=1e-13)


@ORDERS
def test_gradients_are_the_derivatives_of_the_basis(order):
    xi, h = random_points(seed=1), 1e-6
    G = reference_gradients(order, xi)
    for r in range(3):
        d = np.zeros(3)
        d[r] = h
        fd = (basis(barycentric(xi + d), order) - basis(barycentric(xi - d), order)) / (2 * h)
        assert np.allclose(G[:, :, r], fd, rtol=0, atol=1e-8)     # central difference: exact for quadratics


@ORDERS
def test_exact_reproduction_of_complete_polynomials(order):
    """Σ_j f(x_j) N_j(x) = f(x) and Σ_j f(x_j) ∇N_j(x) = ∇f(x) for every polynomial f of degree `order`."""
    rng = np.random.default_rng(2)
    c, g, H = rng.standard_normal(), rng.standard_normal(3), rng.standard_normal((3, 3))
    H = (order == 2) * (H + H.T)
    f = lambda x: c + x @ g + 0.5 * np.einsum("...i,ij,...j->...", x, H, x)   # noqa: E731
    grad_f = lambda x: g + x @ H                                             # noqa: E731
    nodes, xi = reference_nodes(order), random_points(seed=3)
    assert np.allclose(basis(barycentric(xi), order) @ f(nodes), f(xi), rtol=0, atol=1e-13)
    assert np.allclose(np.einsum("pjr,j->pr", reference_gradients(order, xi), f(nodes)), grad_f(xi),
                       rtol=0, atol=1e-12)


def test_isoparametric_map_of_the_reference_cell_is_the_identity():
    """J = Σ_j x_j ⊗ ∂N_j/∂ξ with the reference nodes as x_j is I everywhere in the cell."""
    xi = random_points(seed=4)
    for order in (1, 2):
        G = reference_gradients(order, xi)
        assert np.allclose(np.einsum("pjr,ja->par", G, reference_nodes(order)), np.eye(3), rtol=0, atol=1e-13)


def test_bad_order_is_refused():
    for order in (0, 3, "2"):
        with pytest.raises(ValueError, match="allowed 1 or 2"):
            reference_nodes(order)


def test_vtk_permutation_puts_each_edge_node_where_vtk_wants_it():
    assert sorted(DOLFINX_TO_VTK_TET10) == list(range(10))
    vtk = reference_nodes(2)[DOLFINX_TO_VTK_TET10]
    for e, (a, b) in enumerate(VTK_EDGES):
        assert np.array_equal(vtk[4 + e], 0.5 * (vtk[a] + vtk[b]))


@ORDERS
def test_it_is_the_dolfinx_element(order):
    """Node order and basis are basix's Lagrange tetrahedron, the element of dolfinx's spaces."""
    basix = pytest.importorskip("basix")
    el = basix.create_element(basix.ElementFamily.P, basix.CellType.tetrahedron, order,
                              basix.LagrangeVariant.equispaced)
    assert np.allclose(el.points, reference_nodes(order), rtol=0, atol=1e-15)
    if order == 2:
        assert [tuple(e) for e in basix.topology(basix.CellType.tetrahedron)[1]] == list(EDGES)
    xi = random_points(seed=5)
    tab = el.tabulate(1, xi)[..., 0]                                  # (1 + 3, p, nn): N, ∂N/∂ξ_r
    assert np.allclose(tab[0], basis(barycentric(xi), order), rtol=0, atol=1e-13)
    assert np.allclose(np.moveaxis(tab[1:], 0, -1), reference_gradients(order, xi), rtol=0, atol=1e-12)
