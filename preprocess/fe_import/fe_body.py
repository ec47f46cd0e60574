"""Imported FE arrays -> the arrays of an FEBody (preprocess/body_model.py), in SI units.

What the reduce stage needs of a body is K, the scalar consistent mass M_s (M = M_s ⊗ I3), the
node coordinates and cells; the mass properties and the inertia shape integrals follow from
M_s and the nodes (preprocess/shape_integrals.py, reduce/invariants.py: ∫ρ dV = 1ᵀ M_s 1,
∫ρ x dV = Xᵀ M_s 1, ∫ρ x xᵀ dV = Xᵀ M_s X), as for a meshed body. These hold for any
isoparametric element whose shape functions sum to one and interpolate x (Σ N_i = 1,
Σ N_i X_i = x), whatever code integrated M, and are exact when its quadrature integrates
polynomials of degree 2 in x (the same route as Exudyn's FEM interface: the mass-weighted
integrals from the mass matrix and the nodal coordinates).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from contracts.errors import InputError
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10
from contracts.tensors import inertia

from ..element_integrals import corner_volumes, moments, volume
from ..fe_file import SYMMETRY_RTOL, sparse_asymmetry
from ..mass_properties import mass_properties
from .inp import Deck
from .matrix import EntryList

# the deck's C3D10 node order (corners, then the midpoints of edges 1-2, 2-3, 3-1, 1-4, 2-4, 3-4)
# is VTK's; cells[:, ABAQUS_TO_DOLFINX_TET10] is the cell in dolfinx order
ABAQUS_TO_DOLFINX_TET10 = np.argsort(DOLFINX_TO_VTK_TET10)
# a hexahedron's corners (C3D8 / C3D20 nodes 1-8: face 1-2-3-4, then 5-6-7-8 above it) as six
# tetrahedra about the diagonal 1-7: for the ParaView mesh, point location and the volume
HEX_TETS = np.array([[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6], [0, 5, 1, 6]])
MASS_BLOCK_RTOL = 1e-9            # M against M_s ⊗ I3: printed digits (13 or more) of the exports
DENSITY_RTOL = 1e-3              # 1ᵀ M_s 1 against ρ V: the exporter's volume quadrature of curved cells
SINGULAR_PIVOT = 1e-9             # an LU pivot of M_s below this share of the largest: M is singular


def body_cells(deck: Deck, where: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(labels of the element nodes, ascending; cells as indices into them; Lagrange order):
    quadratic tetrahedra in dolfinx order (order 2); linear tetrahedra as they are and
    hexahedra as six corner tetrahedra each (order 1: the cells show the mesh and locate points;
    C3D20's edge nodes belong to the model but to no cell)."""
    kinds = sorted(deck.elements)
    if "C3D10" in kinds and len(kinds) > 1:
        raise InputError(where, ", ".join(kinds), "mixes quadratic tetrahedra with other elements; allowed: "
                         "C3D10 alone, or any of C3D4, C3D8, C3D20")
    labels = np.unique(np.concatenate([c.ravel() for c in deck.elements.values()]))
    missing = np.setdiff1d(labels, deck.labels)
    if len(missing):
        raise InputError(where, int(missing[0]), "an element's node that no *NODE line defines")
    if kinds == ["C3D10"]:
        cells, order = deck.elements["C3D10"][:, ABAQUS_TO_DOLFINX_TET10], 2
    else:
        parts = [deck.elements["C3D4"]] if "C3D4" in deck.elements else []
        parts += [deck.elements[k][:, :8][:, HEX_TETS].reshape(-1, 4) for k in ("C3D8", "C3D20") if k in deck.elements]
        cells, order = np.vstack(parts), 1
    return labels, np.searchsorted(labels, cells), order


def element_cells(deck: Deck, labels: np.ndarray) -> dict:
    """{element name: cells as indices into `labels`} in the node order of preprocess/elements:
    C3D10 in dolfinx order, the others as the deck numbers them."""
    out = {k: np.searchsorted(labels, c) for k, c in sorted(deck.elements.items())}
    if "C3D10" in out:
        out["C3D10"] = out["C3D10"][:, ABAQUS_TO_DOLFINX_TET10]
    return {k: v.astype(np.int64) for k, v in out.items()}


def node_coordinates(deck: Deck, labels: np.ndarray) -> np.ndarray:
    return deck.coords[np.searchsorted(deck.labels, labels)]


def tet_volume(nodes: np.ndarray, cells: np.ndarray) -> float:
    """Σ |det| / 6 of the cells' corner tetrahedra: the volume of straight-sided elements."""
    return float(np.abs(corner_volumes(nodes, cells)).sum())


def oriented(nodes: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Linear tetrahedra with positive volume (two corners swapped where negative)."""
    flip = corner_volumes(nodes, cells) < 0
    out = cells.copy()
    out[flip, 1], out[flip, 2] = cells[flip, 2], cells[flip, 1]
    return out


def global_matrix(e: EntryList, labels: np.ndarray, deck_labels: np.ndarray, field: str, path: str) -> sp.csr_matrix:
    """The (3n x 3n) matrix of an entry list, dof 3*i + k displacement k of node labels[i]:
    every row names an element node and a displacement direction, every such dof is a row
    (DOF counts match), one triangle is mirrored (the exports write the upper or the lower
    triangle, or both), and the matrix is symmetric."""
    n = len(labels)
    idx = np.minimum(np.searchsorted(labels, e.label), n - 1)
    bad = labels[idx] != e.label
    if bad.any():
        label = int(e.label[bad][0])
        where = "is on no element of the .inp" if label in set(deck_labels.tolist()) else "is not in the .inp"
        raise InputError(field, path, f"node {label} of a matrix row {where}; allowed: the nodes of the deck's "
                                      "*ELEMENT lines")
    if not np.isin(e.direction, (1, 2, 3)).all():
        d = int(e.direction[~np.isin(e.direction, (1, 2, 3))][0])
        raise InputError(field, path, f"DOF {d} of a matrix row; allowed: 1, 2, 3 (solid elements carry "
                                      "displacements only)")
    dof = 3 * idx + e.direction - 1
    if len(np.unique(dof)) != len(dof) or len(dof) != 3 * n:
        raise InputError(field, path, f"mismatched DOF counts: {len(np.unique(dof))} distinct rows, allowed: "
                                      f"3 per element node = {3 * n} (a free-free export without *BOUNDARY)")
    rows, cols, values = e.rows, e.cols, e.values
    off = rows != cols
    if off.any() and ((rows[off] < cols[off]).all() or (rows[off] > cols[off]).all()):
        rows, cols, values = (np.concatenate([a, b[off]]) for a, b in ((rows, cols), (cols, rows), (values, values)))
    A = sp.coo_matrix((values, (dof[rows], dof[cols])), shape=(3 * n, 3 * n)).tocsr()
    A.sum_duplicates()
    A.sort_indices()
    asym = sparse_asymmetry(A)
    if asym > SYMMETRY_RTOL:
        raise InputError(field, path, f"asymmetry {asym:.3g} of its largest entry; allowed: symmetric to "
                                      f"{SYMMETRY_RTOL:g} (a linear elastic K or M)")
    return A


def scalar_mass(M: sp.csr_matrix, field: str, path: str) -> sp.csr_matrix:
    """M_s with M = M_s ⊗ I3 (a solid element's translational mass: the same for x, y, z and
    no coupling between directions); refused otherwise."""
    M_s = M[0::3, 0::3].tocsr()
    top = np.abs(M.data).max(initial=0.0)
    rest = abs(M - sp.kron(M_s, sp.identity(3), format="csr"))
    off = rest.max() / top if top > 0 else 1.0
    if not off <= MASS_BLOCK_RTOL:
        raise InputError(field, path, f"is not M_s ⊗ I3 (directions differ or couple: {off:.3g} of its largest "
                                      f"entry); allowed: a solid's mass, the same in x, y and z to {MASS_BLOCK_RTOL:g}")
    if not M_s.diagonal().min() > 0:
        raise InputError(field, path, f"diagonal entry {M_s.diagonal().min():.6g}; allowed: > 0 (a mass matrix)")
    return M_s


def check_density(M_s: sp.csr_matrix, nodes: np.ndarray, elements: dict, rho: float, field: str, path: str):
    """Refuses an M_s whose total mass 1ᵀ M_s 1 is not ρ V of the deck's elements (any
    element's consistent or row-sum lumped mass integrates ρ Σ N_i = ρ over its volume): a
    mass matrix of another model, or written in another unit than the deck's density."""
    m, V = float(M_s.sum()), volume(nodes, elements)
    if not abs(m - rho * V) <= DENSITY_RTOL * rho * V:
        raise InputError(field, path, f"total mass {m:.6g} kg is {m / (rho * V):.4g} x the deck's density {rho:.6g} "
                                      f"kg/m³ times its elements' volume {V:.6g} m³; allowed: "
                                      f"equal to {DENSITY_RTOL:g} (the mass of the deck's model, in the deck's units)")


def lumped_inertia_gap(M_s: sp.csr_matrix, nodes: np.ndarray, elements: dict) -> float | None:
    """For a lumped (diagonal) M_s: max |J_lumped − J_elements| / max |J_elements|, J the inertia
    about the centre of mass, J_elements that of the elements at the uniform density that gives
    M_s's total mass (element_integrals.moments); None for a mass matrix that is not diagonal.
    Row-sum lumping keeps mass and first moment, so the inertia shape integrals (second
    moments of M_s) are where it approximates."""
    if (M_s - sp.diags(M_s.diagonal())).count_nonzero():
        return None
    lumped = mass_properties(M_s, nodes)
    V, S, P = moments(nodes, elements)
    m = lumped["mass"]
    rho, c = m / V, S / V
    Pc = rho * (P - V * np.outer(c, c))
    J = inertia(Pc)
    return float(np.abs(lumped["inertia"] - J).max() / np.abs(J).max())


def mass_rank_deficit(M_s: sp.csr_matrix) -> int:
    """How many LU pivots of M_s (symmetric pivoting, fill-reducing order) fall below
    SINGULAR_PIVOT of the largest: 0 for a positive definite M_s; > 0 for a singular one, e.g.
    CalculiX's C3D10 mass on 4 integration points (measured: one pivot 7e-13 of the largest, the
    next 2e-2, on a 933-node box whose M_s has rank 932)."""
    lu = sla.splu(M_s.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    pivots = np.abs(lu.U.diagonal())
    return int(np.count_nonzero(pivots < SINGULAR_PIVOT * pivots.max()))


def node_set_indices(deck: Deck, labels: np.ndarray) -> dict:
    """Each *NSET as indices into the body's nodes (labels of nodes on no element dropped)."""
    return {name: np.flatnonzero(np.isin(labels, members)) for name, members in deck.nsets.items()}
