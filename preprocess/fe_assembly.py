"""dolfinx assembly of the FE body: scalar consistent mass M_s and isotropic linear-elastic stiffness K, and its materials.

Lagrange P1/P2 spaces, per-region materials (DG0 fields on cell tags; `cell_lame` the same
Lamé parameters per cell of the gathered model).

The vector mass M = M_s ⊗ I3 is not assembled: it follows from M_s exactly (see
shape_integrals.py); the tests check it against a direct dolfinx assembly.
"""
from __future__ import annotations

import dolfinx.fem.petsc
import numpy as np
import ufl
from dolfinx import fem

from contracts.isotropic import lame


def function_spaces(mesh, order: int):
    """Scalar space V_s and vector space V (block size 3, dof 3*i+k is component k of node i)
    sharing one node numbering."""
    V_s = fem.FunctionSpace(mesh, ("Lagrange", order))
    V = fem.VectorFunctionSpace(mesh, ("Lagrange", order))
    if not np.array_equal(V.dofmap.list.array, V_s.dofmap.list.array):
        raise RuntimeError("scalar and vector Lagrange spaces number their nodes differently")
    return V_s, V


def cell_lame(cell_regions: np.ndarray, regions: dict, materials: dict) -> np.ndarray:
    """(ncells, 2): the Lamé parameters (lambda, mu) of each cell, from the material of its region
    (`regions`: name -> cell tag, `materials`: name -> {E, nu, rho})."""
    out = np.full((len(cell_regions), 2), np.nan)
    for region, tag in regions.items():
        out[cell_regions == tag] = lame(materials[region]["E"], materials[region]["nu"])
    if np.isnan(out).any():
        raise ValueError(f"cell tag {cell_regions[np.isnan(out[:, 0])][0]} is no region of the body")
    return out


def material_fields(mesh, cell_tags, materials_by_tag: dict):
    """DG0 fields rho, lambda, mu: `materials_by_tag` maps a cell tag to {E, nu, rho}."""
    Q = fem.FunctionSpace(mesh, ("DG", 0))
    rho, lam, mu = (fem.Function(Q) for _ in range(3))
    cell_dofs = Q.dofmap.list.array
    for tag, mat in materials_by_tag.items():
        dofs = cell_dofs[cell_tags.indices[cell_tags.values == tag]]
        l, m = lame(mat["E"], mat["nu"])
        rho.x.array[dofs], lam.x.array[dofs], mu.x.array[dofs] = mat["rho"], l, m
    for f in (rho, lam, mu):
        f.x.scatter_forward()
    return rho, lam, mu


def _assemble(a, mat_type=None):
    form = fem.form(a)
    A = dolfinx.fem.petsc.create_matrix(form, mat_type)
    dolfinx.fem.petsc.assemble_matrix(A, form)
    A.assemble()
    return A


def scalar_mass(V_s, rho):
    """M_s[i, j] = ∫ ρ φ_i φ_j dV (docs/theory.md (3.1): every shape integral follows from it)."""
    u, v = ufl.TrialFunction(V_s), ufl.TestFunction(V_s)
    return _assemble(rho * u * v * ufl.dx)


def stiffness(V, lam, mu):
    """K = ∫ σ(u) : ε(v) dV with σ = 2μ ε + λ tr(ε) I (isotropic Hooke's law)."""
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    eps = lambda w: ufl.sym(ufl.grad(w))  # noqa: E731
    sigma = 2 * mu * eps(u) + lam * ufl.tr(eps(u)) * ufl.Identity(3)
    # BAIJ: dolfinx inserts 3x3 blocks (MatSetValuesBlockedLocal); AIJ expands them entry by entry
    return _assemble(ufl.inner(sigma, eps(v)) * ufl.dx, "baij")


def volume(mesh) -> float:
    local = fem.assemble_scalar(fem.form(fem.Constant(mesh, 1.0) * ufl.dx(domain=mesh)))
    return mesh.comm.allreduce(local)
