"""Abaqus matrix export: the files `*MATRIX GENERATE, STIFFNESS, MASS` with `*MATRIX OUTPUT`
writes (job_STIF1.mtx, job_MASS1.mtx; Abaqus 2021 Analysis User's Guide, "Generating matrices").

Two layouts, one entry per line:
  FORMAT=MATRIX INPUT:  node, dof, node, dof, value    (nodes by label)
  FORMAT=COORDINATE:    row, column, value             (1-based equation numbers)
Equation numbers are those of Abaqus's DOF order, node by node in ascending label and x, y, z
within a node; they name nodes only when every node of the deck carries its three
displacements, which `equations_by_node` requires of the caller (DOF counts are checked there).
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError

from .matrix import EntryList, integers, numeric_table


def parse_mtx(text: str, labels: np.ndarray, where: str) -> EntryList:
    """The entries of one .mtx file; `labels` the deck's node labels (ascending), used for the
    coordinate layout's equation numbers."""
    table = numeric_table(text, (3, 5), where)
    if table.shape[1] == 5:
        n1, d1, n2, d2 = (integers(table[:, k], where, w) for k, w in
                          ((0, "node label"), (1, "dof"), (2, "node label"), (3, "dof")))
        keys = np.unique(np.concatenate([np.stack([n1, d1], 1), np.stack([n2, d2], 1)]), axis=0)
        index = {(int(a), int(b)): i for i, (a, b) in enumerate(keys)}
        rows = np.array([index[(int(a), int(b))] for a, b in zip(n1, d1)], dtype=np.int64)
        cols = np.array([index[(int(a), int(b))] for a, b in zip(n2, d2)], dtype=np.int64)
        return EntryList(rows, cols, table[:, 4], keys[:, 0], keys[:, 1])
    rows, cols = (integers(table[:, k], where, "row number") - 1 for k in (0, 1))
    return EntryList(rows, cols, table[:, 2], *equations_by_node(int(max(rows.max(), cols.max())) + 1, labels, where))


def equations_by_node(n_equations: int, labels: np.ndarray, where: str) -> tuple:
    """(label, direction) of each equation of the coordinate layout: three per node in
    ascending label order. The count must be three per deck node."""
    if n_equations != 3 * len(labels):
        raise InputError(where, f"{n_equations} equations", f"mismatched DOF counts: the deck's {len(labels)} "
                         f"nodes carry {3 * len(labels)} displacement DOFs (FORMAT=COORDINATE numbers the "
                         "equations of every node; export with FORMAT=MATRIX INPUT to name nodes)")
    return np.repeat(labels, 3), np.tile(np.arange(1, 4), len(labels))
