"""The solid elements of preprocess/elements, each against what it must do exactly: reproduce
the polynomial fields it is complete for, integrate a uniform strain's energy exactly with its
stiffness rule (the patch test), and its rules integrate the degree they claim."""
import numpy as np
import pytest

from preprocess import element_integrals
from preprocess.elements import hex8, hex20, tet4, tet10
from contracts.isotropic import lame
from preprocess.fe_file import strain_states
from preprocess.fe_import.elastic import isotropic_C

EPS = np.finfo(float).eps
RNG = np.random.default_rng(7)
ELEMENTS = {"tet4": (tet4, 1), "tet10": (tet10, 2), "hex8": (hex8, 1), "hex20": (hex20, 2)}   # degree of completeness


def _inside(el, k):
    """k random reference points inside the cell."""
    if el in (tet4, tet10):
        p = RNG.dirichlet(np.ones(4), size=k)
        return p[:, 1:]
    return RNG.uniform(-1, 1, (k, 3))


def _affine():
    """A random well-shaped affine map x = A ξ + b (det A > 0)."""
    A = np.eye(3) + 0.3 * RNG.standard_normal((3, 3))
    if np.linalg.det(A) < 0:
        A[:, 0] *= -1
    return A, RNG.standard_normal(3)


@pytest.mark.parametrize("name", ELEMENTS)
def test_element_reproduces_the_polynomials_it_is_complete_for(name):
    """A field p(ξ) of degree <= the element's completeness, interpolated at the nodes, is p
    everywhere, and so are its gradients (sums of up to 20 products of O(1) numbers: 1e-13)."""
    el, degree = ELEMENTS[name]
    xi = _inside(el, 50)
    c = RNG.standard_normal(10)
    def p(x):
        lin = c[0] + x @ c[1:4]
        return lin if degree == 1 else lin + c[4] * x[:, 0] ** 2 + c[5] * x[:, 1] * x[:, 2] + c[6] * x[:, 2] ** 2 \
            + c[7] * x[:, 0] * x[:, 1] + c[8] * x[:, 1] ** 2 + c[9] * x[:, 0] * x[:, 2]
    def dp(x):
        g = np.tile(c[1:4], (len(x), 1))
        if degree == 2:
            g += np.stack([2 * c[4] * x[:, 0] + c[7] * x[:, 1] + c[9] * x[:, 2],
                           c[5] * x[:, 2] + c[7] * x[:, 0] + 2 * c[8] * x[:, 1],
                           c[5] * x[:, 1] + 2 * c[6] * x[:, 2] + c[9] * x[:, 0]], axis=1)
        return g
    values = p(el.NODES)
    assert np.abs(el.shape(xi) @ values - p(xi)).max() < 1e-13
    assert np.abs(np.einsum("pjr,j->pr", el.gradients(xi), values) - dp(xi)).max() < 1e-13


def _monomial_integral(el, e):
    """Exact ∫ ξ^e over the reference cell: the cube [-1, 1]³ or the unit tetrahedron
    (∫ ξ^a η^b ζ^c = a! b! c! / (a + b + c + 3)!)."""
    from math import factorial
    if el in (tet4, tet10):
        return factorial(e[0]) * factorial(e[1]) * factorial(e[2]) / factorial(sum(e) + 3)
    return np.prod([0.0 if k % 2 else 2.0 / (k + 1) for k in e])


@pytest.mark.parametrize("name", ELEMENTS)
def test_rules_integrate_the_degree_they_claim(name):
    """Stiffness rules: total degree 2(p − 1) on tetrahedra, 2p per direction on hexahedra;
    geometric rules 3(p − 1) and 3p (p the element's degree): every such monomial to the
    round-off of a q-term sum, q ε Σ |w_q ξ_q^e|."""
    el, p = ELEMENTS[name]
    tet = el in (tet4, tet10)
    for rule, d in (("stiffness_rule", 2 * (p - 1) if tet else 2 * p), ("geometric_rule", 3 * (p - 1) if tet else 3 * p)):
        x, w = getattr(el, rule)()
        for e in np.ndindex(d + 1, d + 1, d + 1):
            if tet and sum(e) > d:
                continue
            values = np.prod(x ** np.array(e), axis=1)
            assert abs(w @ values - _monomial_integral(el, e)) <= len(w) * EPS * (np.abs(w) @ np.abs(values)), (rule, e)


@pytest.mark.parametrize("name", ELEMENTS)
def test_stiffness_integrates_a_uniform_strains_energy_exactly(name):
    """On one affinely mapped cell: uᵀ K u = V εᵀ C ε for the six unit strains (Uᵀ K U / V = C),
    V = |det A| × the reference volume; round-off: sums of ~nn² q terms, 1e-13 of max C."""
    el, _ = ELEMENTS[name]
    A, b = _affine()
    X = el.NODES @ A.T + b
    lam, mu = lame(2.1e11, 0.3)
    cells = np.arange(len(X))[None]
    K = element_integrals.stiffness(X, {el.NAME: cells}, lam, mu).toarray()
    V = np.linalg.det(A) * (1 / 6 if el in (tet4, tet10) else 8.0)
    assert element_integrals.volume(X, {el.NAME: cells}) == pytest.approx(V, rel=1e-14)
    U = strain_states(X)
    C = isotropic_C(lam, mu)
    assert np.abs(U.T @ K @ U / V - C).max() < 1e-13 * C.max()
