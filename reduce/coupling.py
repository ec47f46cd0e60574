"""Interfaces condensed to a 6-dof point: rigid (RBE2-like) and average (RBE3-like) coupling,
and the transformation u = T ũ that replaces interface motions by their 6-dof masters.

A rigid motion of the interface about its center c: u_i = t + θ × r_i = A_i [t; θ] with
A_i = [I, −[r_i]×], r_i = x_i − c.
- rigid:   every interface node follows its master exactly, u_itf = A g.
- average: the master is the weighted least-squares rigid fit of the node motions,
           g = G u_itf with G = (Aᵀ W A)⁻¹ Aᵀ W (weights: nodal masses); it adds no stiffness.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from contracts.errors import InputError
from contracts.tensors import skew

COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")


def rigid_map(X: np.ndarray, center) -> np.ndarray:
    """A (3k x 6): interleaved node displacements of a rigid motion [t; θ] about `center`."""
    r = X - np.asarray(center)
    A = np.zeros((len(r), 3, 6))
    A[:, :, :3] = np.eye(3)
    A[:, :, 3:] = -skew(r)
    return A.reshape(-1, 6)


def rigid_fit(X: np.ndarray, center, weights: np.ndarray) -> np.ndarray:
    """G (6 x 3k): weighted least-squares rigid motion [t; θ] of the nodes' displacements."""
    A = rigid_map(X, center)
    w = np.repeat(weights, 3)
    AtW = A.T * w
    return la.pinv(AtW @ A, rtol=1e-12) @ AtW


def interface_dofs(nodes: np.ndarray) -> np.ndarray:
    return (3 * np.asarray(nodes)[:, None] + np.arange(3)).ravel()


def injected_rows(T: sp.spmatrix) -> np.ndarray | None:
    """The rows of T's columns when T only picks DOFs (each column one entry 1, the rows
    ascending: kept DOFs with no interface condensed into them), else None. Then Tᵀ A T is A's
    principal submatrix on those rows, picked without sparse products."""
    T = sp.csc_matrix(T)
    if T.nnz != T.shape[1] or not np.all(np.diff(T.indptr) == 1) or not np.all(T.data == 1.0):
        return None
    rows = T.indices
    return rows if np.all(np.diff(rows) > 0) else None


@dataclass
class Transform:
    """u = T ũ. The columns of T are the kept original dofs (in order), then the kept master
    components of each condensed interface; `master_cols[name][j]` is the column of component
    j (x, y, z, rx, ry, rz) of interface `name`, or -1 where it is fixed."""
    T: sp.csr_matrix
    master_cols: dict


def build_transform(X: np.ndarray, interfaces: dict, nodal_masses: np.ndarray, fixed: dict) -> Transform:
    """Condense each interface in `interfaces` (name -> Interface) to its master; `fixed` maps an
    interface name to the components held at zero (e.g. all six for a Craig–Bampton frame)."""
    ndof = 3 * len(X)
    names = list(interfaces)
    seen: dict[int, str] = {}
    for name in names:
        for i in interfaces[name].nodes:
            if i in seen:
                raise InputError(f"interfaces.{name}.select", name,
                                 f"shares nodes with interface '{seen[i]}'; allowed: disjoint node sets")
            seen[int(i)] = name
    eliminated = np.zeros(ndof, dtype=bool)
    pivots = {}
    for name in names:
        itf = interfaces[name]
        dofs = interface_dofs(itf.nodes)
        if itf.coupling == "rigid":
            eliminated[dofs] = True
            pivots[name] = (dofs, None, rigid_map(X[itf.nodes], itf.center))
        else:
            G = rigid_fit(X[itf.nodes], itf.center, nodal_masses[itf.nodes])
            _, _, perm = la.qr(G, pivoting=True, mode="economic")
            p, o = perm[:6], perm[6:]
            Gp_inv = la.inv(G[:, p])
            eliminated[dofs[p]] = True
            # G_p u_p + G_o u_o = g  =>  u_p = G_p⁻¹ g − G_p⁻¹ G_o u_o
            pivots[name] = (dofs[p], (dofs[o], -Gp_inv @ G[:, o]), Gp_inv)
    kept = np.flatnonzero(~eliminated)
    col_of_dof = -np.ones(ndof, dtype=np.int64)
    col_of_dof[kept] = np.arange(len(kept))
    rows, cols, vals = [kept], [np.arange(len(kept))], [np.ones(len(kept))]
    next_col = len(kept)
    master_cols = {}
    for name in names:
        fixed_here = set(fixed.get(name, ()))
        mc = -np.ones(6, dtype=np.int64)
        for j, comp in enumerate(COMPONENTS):
            if comp not in fixed_here:
                mc[j] = next_col
                next_col += 1
        master_cols[name] = mc
        prow, other, Bm = pivots[name]
        keep = mc >= 0
        r, c = np.meshgrid(prow, mc[keep], indexing="ij")
        rows.append(r.ravel()), cols.append(c.ravel()), vals.append(Bm[:, keep].ravel())
        if other is not None:
            odofs, B = other
            r, c = np.meshgrid(prow, col_of_dof[odofs], indexing="ij")
            rows.append(r.ravel()), cols.append(c.ravel()), vals.append(B.ravel())
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(ndof, next_col))
    return Transform(T, master_cols)
