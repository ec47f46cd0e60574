"""FE operators beyond M and K, by dolfinx on the FE model's own mesh: the geometric stiffness K_G of a stress state.

For a displacement u_c (docs/theory.md (6.2)):
  K_G(u_c)(u, v) = ∫ σ_c,ij ∂u_k/∂x_i ∂v_k/∂x_j dV,   σ_c = 2μ ε(u_c) + λ tr ε(u_c) I,
the initial-stress stiffness of the linearised Green–Lagrange strain (Shabana, Dynamics of
Multibody Systems, 3rd ed., sec. 5.7; Wallrapp 1994, the SID file's geometric stiffness terms),
assembled MPI-parallel.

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

from contracts.p2_tetrahedron import nodes_per_cell
from contracts.parallel import rows_for, share


def _mesh(comm, nodes, cells, order: int):
    root = comm.rank == 0
    domain = ufl.Mesh(ufl.VectorElement("Lagrange", ufl.tetrahedron, order))
    x = nodes if root else np.zeros((0, 3))
    c = cells.astype(np.int64) if root else np.zeros((0, nodes_per_cell(order)), dtype=np.int64)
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


class GeometricStiffness:
    """K_G(u_c) of an FE body, distributed over `comm`; built collectively from the FEBody `fe`
    (root; None elsewhere). This rank holds the rows `dofs` (FE dof 3 i + k of each local dof:
    the `n_owned` owned ones first, then the ghosts):

        with GeometricStiffness(fe, comm) as K_G:
            K_G.assemble(u[K_G.dofs])          # the stress state of displacement u
            y = K_G.apply(x[K_G.dofs[:K_G.n_owned]])    # owned rows of K_G x, columns of x at once
    """

    def __init__(self, fe, comm):
        root = comm.rank == 0
        order = share(comm, int(fe.order) if root else None)
        mesh = _mesh(comm, fe.nodes if root else None, fe.cells if root else None, order)
        self._V = V = fem.VectorFunctionSpace(mesh, ("Lagrange", order))
        node = _fe_node_of_dof(mesh, V, nodes_per_cell(order))
        lam, mu = _cell_fields(mesh, fe.cell_lame if root else None, comm)
        X = rows_for(comm, fe.nodes if root else None, node)
        if np.abs(V.tabulate_dof_coordinates() - X).max(initial=0.0) > 1e-9 * max(1.0, np.abs(X).max(initial=0.0)):
            raise RuntimeError("dolfinx dof numbering does not match the FE model's nodes")
        self.dofs = (3 * node[:, None] + np.arange(3)).ravel()
        self.n_owned = 3 * V.dofmap.index_map.size_local
        self._uc = fem.Function(V)
        eps = ufl.sym(ufl.grad(self._uc))
        sigma = 2 * mu * eps + lam * ufl.tr(eps) * ufl.Identity(3)
        du, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        self._form = fem.form(ufl.inner(ufl.dot(ufl.grad(du), sigma), ufl.grad(v)) * ufl.dx)
        self._A = dolfinx.fem.petsc.create_matrix(self._form, "baij")   # 3x3 blocks, as fe_assembly.stiffness
        self._x, self._y = self._A.createVecRight(), self._A.createVecLeft()

    def assemble(self, u: np.ndarray) -> None:
        """K_G of the stress state of the displacement u (this rank's values at `dofs`)."""
        self._uc.x.array[:] = u
        self._A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(self._A, self._form)
        self._A.assemble()

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Owned rows (n_owned, m) of K_G x for the owned rows x (n_owned, m)."""
        out = np.empty((self.n_owned, x.shape[1]))
        for j in range(x.shape[1]):
            self._x.array[:] = x[:, j]
            self._A.mult(self._x, self._y)
            out[:, j] = self._y.array
        return out

    def destroy(self) -> None:
        for obj in (self._A, self._x, self._y):
            obj.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
