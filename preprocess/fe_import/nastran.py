"""Nastran bulk data: GRID points and solid elements of a BDF, with the mass and stiffness as
DMIG matrices (in the bulk data, INCLUDEd or not, or a punch file of DMIG cards), read with
pyNastran (a well-kept reader: GRID positions through their CP coordinate systems, both field
widths, continuation cards).

Elements: CTETRA (4 or 10 nodes: corners, then the mid-edge nodes of 1-2, 2-3, 3-1, 1-4, 2-4,
3-4, the C3D10 order) and CHEXA (8 or 20 nodes), as the deck's element names. DMIG columns and
rows are (grid, component): components 1, 2, 3 are the translations; a symmetric matrix
(IFO = 6) holds one triangle.
"""
from __future__ import annotations

import numpy as np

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
                nsets={})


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
