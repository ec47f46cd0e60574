"""CalculiX matrix export: `*FREQUENCY, SOLVER=MATRIXSTORAGE` (CalculiX 2.20 manual, *FREQUENCY)
stops after writing, beside the deck, jobname.sti (stiffness) and jobname.mas (mass): one line
per entry, "row column value" with 1-based row and column, the upper triangle (row <= column,
column by column), and jobname.dof: one line per row, "node.direction" (e.g. 12.3 is node 12,
z). Rows are the free DOFs only (CalculiX removes those of *BOUNDARY conditions); values have
13 significant digits (%.13e), measured on CalculiX 2.20's output.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError

from .matrix import EntryList, integers, numeric_table


def parse_dof(text: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(node label, direction) of each matrix row, from the .dof file's "node.direction" lines."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise InputError(where, "empty", "has no rows; allowed: CalculiX's .dof file, one node.direction per line")
    try:
        pairs = np.array([[int(a), int(b)] for a, _, b in (ln.partition(".") for ln in lines)], dtype=np.int64)
    except ValueError:
        bad = next(ln for ln in lines if not ln.replace(".", "", 1).isdigit())
        raise InputError(where, bad[:60], "is not node.direction (e.g. 12.3)") from None
    return pairs[:, 0], pairs[:, 1]


def parse_matrix(text: str, dof: tuple, where: str) -> EntryList:
    """The entries of a .sti or .mas file, rows named by the .dof file's (label, direction)."""
    table = numeric_table(text, (3,), where)
    rows, cols = (integers(table[:, k], where, "row number") - 1 for k in (0, 1))
    top = int(max(rows.max(), cols.max())) + 1
    if top > len(dof[0]):
        raise InputError(where, f"row {top}", f"mismatched DOF counts: the .dof file names {len(dof[0])} rows")
    return EntryList(rows, cols, table[:, 2], dof[0], dof[1])
