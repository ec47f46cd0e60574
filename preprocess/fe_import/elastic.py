"""The isotropic elastic material of an imported K, for the stresses of an imported body, and
the check that K is that material's K of the mesh's elements.

An imported K comes from another code, so a material is taken only after K has confirmed it:

1. Patch test. For elements complete to degree 1 a uniform strain u = ε x is represented
   exactly, and its energy is uᵀ K u = V εᵀ C ε (Zienkiewicz & Taylor vol. 1, 6th ed., §9.4):
   the six unit engineering strains give C_K = Uᵀ K U / V. A material stated by the file
   (*ELASTIC) or declared (fe_model.material) must give C_K within the round-off of K; without
   one, an isotropic C = λ m mᵀ + μ diag(2, 2, 2, 1, 1, 1) is fitted to C_K (least squares)
   and taken when it reproduces C_K within that round-off.
2. Element check. K assembled from the elements (preprocess.element_integrals, the exporting
   codes' full integration) with that (λ, μ) must equal the imported K within its round-off:
   then the element formulation (not reduced, hybrid or incompatible-mode) and the material
   of every element are confirmed, and stresses from the element's shape functions are the
   stresses of K's own displacement field. Otherwise stresses are not available.

Round-off of K: each entry printed with d significant digits (0.5·10^(1−d) relative; d of the
negative or the positive entries, the fewer) and summed
by both codes over at most s elements x q quadrature points (2 s q ε relative to the largest
entry, ε the float64 unit round-off).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError
from contracts.isotropic import lame

from .. import element_integrals
from ..elements import element_of
from ..fe_file import strain_states

ISO_LAMBDA = np.outer([1, 1, 1, 0, 0, 0], [1, 1, 1, 0, 0, 0]).astype(float)
ISO_MU = np.diag([2.0, 2, 2, 1, 1, 1])
SAMPLE = 2000                       # entries read for the printed digits


def printed_digits(values: np.ndarray) -> int:
    """The significant digits the export printed: the most any sampled value needs to be read
    back exactly (Python's shortest round-trip repr), 17 for binary files; of the negative and
    the positive values apart, the fewer: a fixed-width field gives a negative value's sign a
    character, one digit less (pyNastran's large-field DMIG: 11 digits, 10 when negative)."""
    sample = np.asarray(values, float)[:: max(1, len(values) // SAMPLE)]
    most = [max((len(np.format_float_scientific(v, unique=True).split("e")[0].replace("-", "").replace(".", "")
                     .rstrip("0")) for v in sample[sign * sample > 0]), default=17) for sign in (1, -1)]
    return min(17, *most)


def round_off(K: sp.csr_matrix, elements: dict) -> float:
    """Relative round-off of K's entries against its largest: printed digits and both codes' sums."""
    sharing = max(int(np.bincount(c.ravel()).max()) for c in elements.values())
    points = max(len(element_of(c).stiffness_rule()[1]) for c in elements.values())
    return 0.5 * 10.0 ** (1 - printed_digits(K.data)) + 2 * sharing * points * np.finfo(float).eps


def isotropic_C(lam: float, mu: float) -> np.ndarray:
    return lam * ISO_LAMBDA + mu * ISO_MU


def E_nu(lam: float, mu: float) -> tuple[float, float]:
    return mu * (3 * lam + 2 * mu) / (lam + mu), lam / (2 * (lam + mu))


def patch_test(K: sp.csr_matrix, X: np.ndarray, V: float, rel: float) -> tuple[np.ndarray, np.ndarray]:
    """(C_K, its round-off bound, both 6 x 6): C_K = Uᵀ K U / V, the bound rel max|K| |U|ᵀ P |U| / V
    with P the pattern of K."""
    U = strain_states(X)
    P = K.copy()
    P.data = np.ones_like(P.data)
    C = U.T @ (K @ U) / V
    bound = rel * np.abs(K.data).max() * (np.abs(U).T @ (P @ np.abs(U))) / V
    return 0.5 * (C + C.T), bound


def _fit(C: np.ndarray) -> tuple[float, float]:
    """Least-squares (λ, μ) of C = λ m mᵀ + μ diag(2, 2, 2, 1, 1, 1)."""
    A = np.stack([ISO_LAMBDA.ravel(), ISO_MU.ravel()], axis=1)
    (lam, mu), *_ = np.linalg.lstsq(A, C.ravel(), rcond=None)
    return float(lam), float(mu)


def _describe(lam: float, mu: float) -> str:
    E, nu = E_nu(lam, mu)
    return f"E = {E:.10g} Pa, nu = {nu:.10g}"


def stress_material(K: sp.csr_matrix, X: np.ndarray, elements: dict, stated: dict | None) -> tuple[dict, str]:
    """({E, nu, lambda, mu, source} or {} when stresses are not available, the note that says
    which and why). `stated`: {E, nu, source, field} of the declared or the file's material (SI),
    refused in one line when K's patch test contradicts it."""
    rel = round_off(K, elements)
    V = element_integrals.volume(X, elements)
    C_K, bound = patch_test(K, X, V, rel)
    implied = _fit(C_K)
    if stated is not None:
        lam, mu = lame(stated["E"], stated["nu"])
        miss = np.abs(isotropic_C(lam, mu) - C_K) - bound
        if (miss > 0).any():
            raise InputError(stated["field"], {"E": stated["E"], "nu": stated["nu"]},
                             f"K's uniform-strain stiffness (patch test) implies {_describe(*implied)}; allowed: a "
                             f"material within K's round-off {rel:.1g} of it, and K and the nodes as the exporting "
                             "code wrote them (a damaged stiffness file or moved nodes fail this test too)")
        source = stated["source"]
    else:
        lam, mu = implied
        if (np.abs(isotropic_C(lam, mu) - C_K) > bound).any() or not (mu > 0 and 3 * lam + 2 * mu > 0):
            return {}, ("stresses not available: K's uniform-strain stiffness (patch test) is not one isotropic "
                        "material's; declare fe_model.material to be told what K implies")
        source = f"identified from K (patch test: one isotropic material, {_describe(lam, mu)})"
    own = element_integrals.stiffness(X, elements, lam, mu)
    off = abs(own - K).max() / np.abs(K.data).max()
    types = ", ".join(element_of(c).NAME for c in elements.values())
    if not off <= rel:
        return {}, (f"stresses not available: K is not the displacement-based {types} stiffness of one isotropic "
                    f"material ({off:.2g} of its largest entry off, round-off {rel:.1g}): e.g. reduced or hybrid "
                    "integration, incompatible modes, or several materials")
    E, nu = (stated["E"], stated["nu"]) if stated is not None else E_nu(lam, mu)
    return ({"E": E, "nu": nu, "lambda": lam, "mu": mu, "source": source},
            f"stresses from the {types} elements, material {source}; K equals their stiffness to {off:.1g}")
