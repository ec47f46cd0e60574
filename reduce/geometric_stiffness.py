"""Reduced geometric stiffness of a solid body: for each static load case (displacement u_c),
  K_G,c(u, v) = ∫ σ_c,ij ∂u_k/∂x_i ∂v_k/∂x_j dV,   σ_c = 2μ ε(u_c) + λ tr ε(u_c) I,
assembled by dolfinx (MPI-parallel) on the FE model's own mesh, and projected on the modes,
K̂_G,c = Φᵀ K_G,c Φ (m x m, symmetric). This is the initial-stress (geometric) stiffness of the
linearised Green–Lagrange strain (Shabana, Dynamics of Multibody Systems, 3rd ed., sec. 5.7;
Wallrapp 1994, the SID file's geometric stiffness terms).

The FE model's cells and node coordinates rebuild the dolfinx mesh; dolfinx renumbers, so each
local dof is mapped back to its FE node by the cell-wise correspondence of the function space's
and the geometry's dofmaps (the same Lagrange element) and the geometry's input indices.
"""
from __future__ import annotations

import dolfinx.fem.petsc
import numpy as np
import ufl
from dolfinx import fem
from dolfinx.mesh import create_mesh

from contracts.parallel import rows_for, share
from preprocess.fe_assembly import lame


def _mesh(comm, nodes, cells, order: int):
    root = comm.rank == 0
    domain = ufl.Mesh(ufl.VectorElement("Lagrange", ufl.tetrahedron, order))
    nn = 10 if order == 2 else 4
    x = nodes if root else np.zeros((0, 3))
    c = cells.astype(np.int64) if root else np.zeros((0, nn), dtype=np.int64)
    return create_mesh(comm, c, x, domain)


def _fe_node_of_dof(mesh, V, nn: int) -> np.ndarray:
    """FE node index of every local (owned and ghost) node of V (nn nodes per cell)."""
    n_local = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
    out = -np.ones(n_local, dtype=np.int64)
    if len(V.dofmap.list.array):
        vd = V.dofmap.list.array.reshape(-1, nn)
        gd = mesh.geometry.dofmap.array.reshape(-1, nn)
        out[vd] = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[gd]
    return out


def _cell_fields(mesh, fe_cell_lame: np.ndarray | None, comm):
    """DG0 λ and μ from the per-FE-cell Lamé parameters (root), by original cell index."""
    n = share(comm, len(fe_cell_lame) if comm.rank == 0 else None)
    lm = np.ascontiguousarray(fe_cell_lame, dtype=float) if comm.rank == 0 else np.empty((n, 2))
    comm.Bcast(lm, root=0)
    Q = fem.FunctionSpace(mesh, ("DG", 0))
    lam, mu = fem.Function(Q), fem.Function(Q)
    orig = np.asarray(mesh.topology.original_cell_index, dtype=np.int64)
    dofs = Q.dofmap.list.array[: len(orig)]
    lam.x.array[dofs], mu.x.array[dofs] = lm[orig, 0], lm[orig, 1]
    for f in (lam, mu):
        f.x.scatter_forward()
    return lam, mu


def reduced_geometric_stiffness(fe, U, Phi, comm, progress=None) -> np.ndarray | None:
    """K̂_G (k, m, m) on root (None elsewhere) for the static displacements U (root: 3n x k) and
    modes Phi (root: 3n x m) of the FE body `fe` (root)."""
    root = comm.rank == 0
    order = share(comm, int(fe.order) if root else None)
    k, m = share(comm, [int(U.shape[1]), int(Phi.shape[1])] if root else None)
    cell_lame = None
    if root:
        tag_to_region = {tag: r for r, tag in fe.regions.items()}
        cell_lame = np.array([lame(fe.materials[tag_to_region[t]]["E"], fe.materials[tag_to_region[t]]["nu"])
                              for t in fe.cell_regions])
    mesh = _mesh(comm, fe.nodes if root else None, fe.cells if root else None, order)
    V = fem.VectorFunctionSpace(mesh, ("Lagrange", order))
    node = _fe_node_of_dof(mesh, V, 10 if order == 2 else 4)
    lam, mu = _cell_fields(mesh, cell_lame, comm)
    dofs = (3 * node[:, None] + np.arange(3)).ravel()
    local_U, local_Phi = rows_for(comm, U, dofs), rows_for(comm, Phi, dofs)
    X = rows_for(comm, fe.nodes if root else None, node)
    if np.abs(V.tabulate_dof_coordinates() - X).max(initial=0.0) > 1e-9 * max(1.0, np.abs(X).max(initial=0.0)):
        raise RuntimeError("dolfinx dof numbering does not match the FE model's nodes")
    uc = fem.Function(V)
    eps = ufl.sym(ufl.grad(uc))
    sigma = 2 * mu * eps + lam * ufl.tr(eps) * ufl.Identity(3)
    du, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    form = fem.form(ufl.inner(ufl.dot(ufl.grad(du), sigma), ufl.grad(v)) * ufl.dx)
    A = dolfinx.fem.petsc.create_matrix(form, "baij")         # 3x3 blocks, as fe_assembly.stiffness
    x, y = A.createVecRight(), A.createVecLeft()
    owned = 3 * V.dofmap.index_map.size_local
    out = np.zeros((k, m, m))
    for c in range(k):
        uc.x.array[:] = local_U[:, c]
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(A, form)
        A.assemble()
        KP = np.empty((owned, m))
        for j in range(m):
            x.array[:] = local_Phi[:owned, j]
            A.mult(x, y)
            KP[:, j] = y.array
        out[c] = local_Phi[:owned].T @ KP
        if progress is not None and root and (c + 1) % 6 == 0:
            progress.say(f"  geometric stiffness {c + 1}/{k}")
    total = np.zeros_like(out)
    comm.Allreduce(out, total)
    for obj in (A, x, y):
        obj.destroy()
    return 0.5 * (total + total.transpose(0, 2, 1)) if root else None
