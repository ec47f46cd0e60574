"""Sparse matrix entries as exported FE codes write them: one text line per entry, and the map of
matrix rows to (node label, direction)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contracts.errors import InputError


@dataclass
class EntryList:
    """Entries A[rows[k], cols[k]] = values[k] (0-based rows), a row being displacement
    `direction[r]` (1, 2, 3 = x, y, z) of node `label[r]`."""
    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray
    label: np.ndarray
    direction: np.ndarray


def numeric_table(text: str, columns: tuple, where: str) -> np.ndarray:
    """The numbers of a text table of one of the given column counts (commas or blanks between
    numbers; lines starting with '*' are comments), as a (lines, columns) array."""
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("*")]
    if not lines:
        raise InputError(where, "empty", "has no matrix entries")
    width = len(lines[0].replace(",", " ").split())
    if width not in columns:
        raise InputError(where, lines[0].strip()[:60], f"first entry has {width} numbers; allowed: "
                         + " or ".join(map(str, columns)) + " per line")
    try:
        table = np.array(" ".join(lines).replace(",", " ").split(), dtype=float)
    except ValueError:
        table = None
    if table is None or table.size != width * len(lines) or not np.isfinite(table).all():
        bad = next(i for i, ln in enumerate(lines) if not _row_ok(ln, width))
        raise InputError(where, lines[bad].strip()[:60], f"entry {bad + 1} is not {width} finite numbers")
    return table.reshape(len(lines), width)


def _row_ok(line: str, width: int) -> bool:
    try:
        values = [float(t) for t in line.replace(",", " ").split()]
    except ValueError:
        return False
    return len(values) == width and bool(np.isfinite(values).all())


def integers(column: np.ndarray, where: str, what: str) -> np.ndarray:
    """A column of the table that holds integers (node labels, directions, row numbers)."""
    out = column.astype(np.int64)
    if not np.array_equal(out, column) or (out < 1).any():
        bad = column[(out != column) | (out < 1)][0]
        raise InputError(where, float(bad), f"is not a {what}; allowed: integers >= 1")
    return out
