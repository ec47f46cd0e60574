"""The CSR kernels (preprocess/csr.py) and the mass operator (preprocess/shape_integrals.py
VectorMass) against their dense definitions, exactly: they pick and compare stored entries, or
sum the same terms in the same order, so no tolerance is needed."""
import numpy as np
import pytest
import scipy.sparse as sp

from preprocess.csr import asymmetry, principal, upper_principal
from preprocess.interfaces import Interface
from preprocess.shape_integrals import VectorMass, vector_mass
from reduce.coupling import build_transform, injected_rows


def _symmetric(n=60, density=0.15, seed=1):
    A = sp.random(n, n, density=density, random_state=seed, format="csr")
    return (A + A.T + sp.eye(n)).tocsr()


def _shuffled(A):
    """A with some rows' column indices reversed (scipy's fancy indexing can leave them so) and
    one entry split into two duplicates."""
    B = A.copy()
    for i in range(0, A.shape[0], 7):
        a, b = B.indptr[i], B.indptr[i + 1]
        B.indices[a:b], B.data[a:b] = B.indices[a:b][::-1].copy(), B.data[a:b][::-1].copy()
    B.has_sorted_indices = False
    coo = B.tocoo()
    rows, cols, vals = (np.append(x, x[:1]) for x in (coo.row, coo.col, coo.data))
    vals[0] = vals[-1] = 0.5 * coo.data[0]
    return sp.csr_matrix((vals, (rows, cols)), shape=A.shape)


@pytest.mark.parametrize("where", ["upper", "lower", "diagonal"])
def test_asymmetry_is_the_dense_max_of_a_minus_a_transpose(where):
    A = _symmetric()
    assert asymmetry(A) == 0.0 and asymmetry(_shuffled(A)) == 0.0
    i, j = {"upper": (3, 41), "lower": (41, 3), "diagonal": (5, 5)}[where]
    B = A.tolil()
    B[i, j] = B[i, j] + 0.25
    B = B.tocsr()
    D = B.toarray()
    assert asymmetry(B) == np.abs(D - D.T).max() == (0.0 if where == "diagonal" else 0.25)


@pytest.mark.parametrize("where", ["upper", "lower"])
def test_asymmetry_counts_an_entry_without_its_partner(where):
    # a pattern that is not symmetric: the partner of the new entry is not stored at all
    A = _symmetric()
    D = A.toarray()
    i, j = next((i, j) for i in range(60) for j in range(60) if D[i, j] == 0 and D[j, i] == 0 and i != j)
    i, j = (min(i, j), max(i, j)) if where == "upper" else (max(i, j), min(i, j))
    B = A.tolil()
    B[i, j] = -3.0
    B = B.tocsr()
    D = B.toarray()
    assert asymmetry(B) == np.abs(D - D.T).max() == 3.0


def test_upper_principal_is_scipys_triu_of_the_submatrix():
    A = _symmetric(300, 0.05)
    rows = np.flatnonzero(np.random.default_rng(2).random(300) < 0.7)
    for M in (A, _shuffled(A)):
        U = upper_principal(M)
        assert U.has_sorted_indices and (U != sp.triu(A)).nnz == 0 and U.nnz == sp.triu(A).nnz
        U = upper_principal(M, rows)
        ref = sp.triu(A[rows][:, rows])
        assert U.shape == (len(rows), len(rows)) and U.has_sorted_indices
        assert (U != ref).nnz == 0 and U.nnz == ref.nnz


def test_vector_mass_is_m_s_kron_i3():
    M_s = _symmetric(40)
    V, M = VectorMass(M_s), vector_mass(M_s)
    X = np.random.default_rng(3).standard_normal((120, 5))
    for Y in (X, np.asfortranarray(X), X[:, 0]):
        assert np.array_equal(V @ Y, M @ Y)
    assert np.array_equal(V.diagonal(), M.diagonal())
    T = sp.random(120, 4, density=0.3, random_state=5, format="csc")
    assert np.array_equal((V @ T).toarray(), (M @ T).toarray())
    nodes = np.array([1, 4, 5, 17, 39])
    dofs = (3 * nodes[:, None] + np.arange(3)).ravel()
    R = V.restricted(dofs)
    assert np.array_equal(R.explicit().toarray(), M[dofs][:, dofs].toarray())
    assert V.restricted(dofs[1:]) is None and V.restricted(np.array([0, 1, 3])) is None


@pytest.mark.parametrize("coupling", ["rigid", "average"])
def test_injected_rows_of_a_condensation(coupling):
    # a rigid interface only removes its nodes' DOFs: the other DOFs' columns pick them; an
    # average one writes its pivot DOFs in terms of the others: no longer a pick
    X = np.random.default_rng(4).random((30, 3))
    itf = Interface("a", np.arange(6), X[:6].mean(axis=0), coupling)
    tr = build_transform(X, {"a": itf}, np.ones(30), {"a": ["x", "y", "z", "rx", "ry", "rz"]})
    rows = injected_rows(tr.T)
    if coupling == "rigid":
        assert np.array_equal(rows, np.arange(18, 90))
    else:
        assert rows is None


def test_principal_is_scipys_submatrix():
    A = _symmetric(300, 0.05)
    rows = np.flatnonzero(np.random.default_rng(3).random(300) < 0.6)
    for M in (A, _shuffled(A)):
        P = principal(M, rows)
        ref = A[rows][:, rows]
        assert P.shape == (len(rows), len(rows)) and P.has_sorted_indices
        assert (P != ref).nnz == 0 and P.nnz == ref.nnz


def test_upper_principal_of_an_upper_triangle_is_itself():
    U = sp.triu(_symmetric(50)).tocsr()
    V = upper_principal(U)
    assert (V != U).nnz == 0 and np.shares_memory(V.data, U.data)          # no copy
    L = sp.tril(_symmetric(50), k=-1).tocsr() + sp.eye(50, format="csr")
    assert (upper_principal(L) != sp.eye(50)).nnz == 0
