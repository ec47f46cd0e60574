"""Nastran bulk data: GRID points and solid elements of a BDF, with the mass and stiffness as
DMIG matrices (in the bulk data, INCLUDEd or not, or a punch file of DMIG cards), read with
pyNastran (a well-kept reader: GRID positions through their CP coordinate systems, both field
widths, continuation cards).

Elements: CTETRA (4 or 10 nodes: corners, then the mid-edge nodes of 1-2, 2-3, 3-1, 1-4, 2-4,
3-4, the C3D10 order) and CHEXA (8 or 20 nodes), as the deck's element names; the density of
their one MAT1. DMIG columns and rows are (grid, component): components 1, 2, 3 are the
translations; a symmetric matrix (IFO = 6) holds one triangle.

Or K and M in an OP4 file (Nastran's OUTPUT4 format; pyNastran reads its ASCII and binary
forms), the BDF giving the GRIDs and elements. An OP4 matrix names no DOFs: its rows are
Nastran's set order, GRIDs in internal sequence, which is ascending GRID ID without SEQGP
resequencing (MSC Nastran Reference Guide, "Degree-of-Freedom Sets"), components ascending
within a GRID: 6 per GRID (the g-set, KGG / MGG) or 3 per GRID (an a-set whose rotations are
constrained, as a solid model's are). In the deck's basic coordinates only (CD = 0).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError

from .inp import Deck
from .matrix import EntryList

ELEMENTS = {("CTETRA", 4): "C3D4", ("CTETRA", 10): "C3D10", ("CHEXA", 8): "C3D8", ("CHEXA", 20): "C3D20"}


def read_model(path: str, where: str):
    """pyNastran's BDF of `path`, or one line saying what failed."""
    try:
        from pyNastran.bdf.bdf import BDF
    except ImportError:
        raise InputError(f"{where}.format", "nastran", "needs pyNastran (make setup installs it: pip install "
                         "--no-deps pyNastran cpylog docopt-ng colorama)") from None
    model = BDF(debug=None)
    try:
        model.read_bdf(path, punch=_is_punch(path))
    except Exception as e:  # noqa: BLE001 - pyNastran raises many kinds for a bad deck
        text = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise InputError(f"{where}.bdf", path, f"pyNastran cannot read it ({text[:200]})") from None
    return model


def _is_punch(path: str) -> bool:
    """A punch file (.pch) has bulk data cards without the executive and case control decks."""
    return str(path).lower().endswith(".pch")


def deck(model, where: str) -> Deck:
    """The GRID points (basic coordinates) and the solid elements as a Deck."""
    if not model.nodes:
        raise InputError(f"{where}.bdf", "no GRID", "allowed: a bulk data deck with GRID points")
    labels = np.array(sorted(model.nodes), dtype=np.int64)
    coords = np.array([model.nodes[int(n)].get_position() for n in labels], dtype=float)
    cells = {}
    for eid, e in sorted(model.elements.items()):
        key = (e.type, len(e.node_ids))
        if key not in ELEMENTS or any(n is None for n in e.node_ids):
            raise InputError(f"{where}.bdf", f"{e.type} {eid}", "allowed elements: CTETRA (4, 10 nodes), "
                             "CHEXA (8, 20 nodes)")
        cells.setdefault(ELEMENTS[key], []).append(e.node_ids)
    if not cells:
        raise InputError(f"{where}.bdf", "no elements", "allowed: CTETRA or CHEXA elements on the GRID points")
    return Deck(labels=labels, coords=coords, elements={k: np.array(v, dtype=np.int64) for k, v in cells.items()},
                nsets={}, density=_density(model))


def _density(model) -> float | None:
    """RHO of the one MAT1 that the solid elements' PSOLID cards name, when it is given (> 0)."""
    try:
        mids = {model.properties[e.pid].mid for e in model.elements.values()}
        rho = [model.materials[mid].rho for mid in mids]
    except (KeyError, AttributeError):               # a property or material the deck leaves out
        return None
    return float(rho[0]) if len(rho) == 1 and rho[0] and rho[0] > 0 else None


def dmig_entries(model, name: str, field: str) -> EntryList:
    """The DMIG matrix `name` as entries with each row's (grid, component)."""
    if name not in model.dmig:
        raise InputError(field, name, f"no DMIG of that name in the deck; allowed: {', '.join(sorted(model.dmig)) or 'none'}")
    d = model.dmig[name]
    if d.is_complex:
        raise InputError(field, name, "is a complex matrix; allowed: real")
    cols, rows = np.asarray(d.GCj, dtype=np.int64).reshape(-1, 2), np.asarray(d.GCi, dtype=np.int64).reshape(-1, 2)
    values = np.asarray(d.Real, dtype=float)
    dofs, index = np.unique(np.vstack([cols, rows]), axis=0, return_inverse=True)
    index = index.ravel()
    return EntryList(rows=index[len(cols):], cols=index[:len(cols)], values=values,
                     label=dofs[:, 0], direction=dofs[:, 1])


def read_op4(path: str, field: str) -> dict:
    """{name: matrix} of the OP4 file at `path` (ASCII or binary), or one line saying what failed."""
    from pyNastran.op4.op4 import read_op4 as _read_op4
    try:
        return _read_op4(path, debug=False)
    except Exception as e:  # noqa: BLE001 - pyNastran raises many kinds for a bad file
        text = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise InputError(field, path, f"pyNastran cannot read it as an OP4 file ({text[:200]})") from None


def op4_entries(model, matrices: dict, name: str, field: str, path: str) -> EntryList:
    """The OP4 matrix `name` as entries with each row's (grid, component): 3 or 6 rows per
    GRID of the deck in ascending ID (the module's docstring); rotation rows (components 4-6)
    must be empty, as a solid model's are."""
    if name not in matrices:
        raise InputError(field, name, f"no matrix of that name in {path}; allowed: "
                                      f"{', '.join(sorted(matrices)) or 'none'}")
    if model.seqgp or model.spoints:
        card = "SEQGP" if model.seqgp else "SPOINT"
        raise InputError(field, name, f"the deck has {card} cards, so its OP4 row order is not ascending GRID ID; "
                                      "allowed: a deck of GRID points only, without resequencing")
    moved = sorted(n for n, g in model.nodes.items() if g.cd not in (0, None))
    if moved:
        raise InputError(field, name, f"GRID {moved[0]} has displacement coordinate system CD = "
                                      f"{model.nodes[moved[0]].cd}; allowed: CD = 0 (the OP4 rows are then basic x, y, z)")
    A = matrices[name].data
    if np.iscomplexobj(A):
        raise InputError(field, name, "is a complex matrix; allowed: real")
    A = sp.coo_matrix(A)
    grids = np.array(sorted(model.nodes), dtype=np.int64)
    per = A.shape[0] // len(grids) if A.shape[0] % len(grids) == 0 else 0
    if A.shape[0] != A.shape[1] or per not in (3, 6):
        raise InputError(field, name, f"is {A.shape[0]} x {A.shape[1]}; allowed: square, 3 or 6 rows per GRID of "
                                      f"the deck ({3 * len(grids)} or {6 * len(grids)})")
    rows, cols, values = A.row.astype(np.int64), A.col.astype(np.int64), A.data.astype(float)
    keep = values != 0
    rows, cols, values = rows[keep], cols[keep], values[keep]
    if per == 6:
        rotation = (rows % 6 >= 3) | (cols % 6 >= 3)
        if rotation.any():
            r = int(rows[rotation][0])
            raise InputError(field, name, f"has entries on rotation rows (GRID {grids[r // 6]} component {r % 6 + 1}); "
                                          "allowed: rows 4-6 of each GRID empty (solid elements carry displacements only)")
        rows, cols = rows // 6 * 3 + rows % 6, cols // 6 * 3 + cols % 6
    r = np.arange(3 * len(grids))
    return EntryList(rows=rows, cols=cols, values=values, label=grids[r // 3], direction=r % 3 + 1)
