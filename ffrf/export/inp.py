"""An FE body as a CalculiX / Abaqus input deck (.inp): nodes, C3D4 or C3D10 cells, one
elastic material and solid section per region, interface node sets. Model data only: the
user's deck adds its step (*INCLUDE, INPUT=body.inp), e.g. a free–free *FREQUENCY check.

Node order. ffrf's cells are in dolfinx order (contracts/p2_tetrahedron.py: vertices, then
the midpoints of edges (2,3), (1,3), (1,2), (0,3), (0,2), (0,1)). C3D10 numbers its midside
nodes 5–10 on the edges 1-2, 2-3, 3-1, 1-4, 2-4, 3-4 (CalculiX 2.20 manual, section 6.2.5
"Ten-node tetrahedral element (C3D10)"; Abaqus Analysis User's Guide 28.1.1), the order of
VTK's quadratic tetrahedron. Both codes need the corner nodes 1-2-3 anticlockwise seen from
node 4 (positive volume (x2 − x1) × (x3 − x1) · (x4 − x1)); dolfinx numbers vertices by index,
so cells of the other orientation get vertices 2 and 3 swapped (and their midside nodes).

Units: SI (m, kg, s, N, Pa), as in the FE file; the deck says so in a comment line.
"""
from __future__ import annotations

import re

import numpy as np

from contracts.errors import InputError
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10

# a C3D10 cell (Abaqus order) with corners 2 and 3 exchanged: corners 1 3 2 4, midsides on
# the edges 1-3, 3-2, 2-1, 1-4, 3-4, 2-4
_SWAP_C3D10 = np.array([0, 2, 1, 3, 6, 5, 4, 7, 9, 8])
_SWAP_C3D4 = np.array([0, 2, 1, 3])
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
PER_LINE = 16                     # entries per data line (Abaqus: at most 16)
# CalculiX reads a number of at most 20 characters (CalculiX 2.20 manual, section 6.1 "Input
# deck format"): 13 significant digits in exponent notation are 19 with the sign
_NUMBER = "{:.12e}"


def abaqus_cells(nodes: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(c, 4 | 10) dolfinx-ordered cells as C3D4 / C3D10 node lists (0-based), each of positive
    corner volume."""
    ordered = cells[:, DOLFINX_TO_VTK_TET10] if cells.shape[1] == 10 else cells.copy()
    x = nodes[ordered[:, :4]]
    volume = np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3] - x[:, 0])
    swap = _SWAP_C3D10 if cells.shape[1] == 10 else _SWAP_C3D4
    ordered[volume < 0] = ordered[volume < 0][:, swap]
    return ordered


def deck_name(name: str, what: str) -> str:
    """`name` as a set / material name: CalculiX reads names case-insensitively, up to 80
    characters, starting with a letter; anything else is refused rather than renamed."""
    if not _NAME.fullmatch(name) or len(name) > 80:
        raise InputError(what, name, "allowed in a CalculiX / Abaqus deck: a letter, then letters, digits or '_', "
                         "at most 80 characters")
    return name.upper()


def _rows(ids: np.ndarray) -> list:
    """1-based ids, PER_LINE to a data line."""
    return [", ".join(str(int(i)) for i in ids[k:k + PER_LINE]) for k in range(0, len(ids), PER_LINE)]


def deck_text(name: str, nodes: np.ndarray, cells: np.ndarray, cell_regions: np.ndarray, regions: dict,
              materials: dict, node_sets: dict, note: str = "") -> str:
    """The deck's text. `regions`: region name -> cell tag; `materials`: region name -> {E, nu,
    rho}; `node_sets`: set name -> 0-based node indices. Node and element ids are 1-based:
    node i of ffrf is node i + 1, cell j element j + 1."""
    kind = {4: "C3D4", 10: "C3D10"}[cells.shape[1]]
    out = [f"** ffrf export of body '{name}'{': ' + note if note else ''}",
           "** units: SI (m, kg, s, N, Pa; density kg/m^3)",
           f"** {len(nodes)} nodes, {len(cells)} {kind} elements; node i + 1 is ffrf node i, element j + 1 ffrf cell j",
           "*HEADING", f"ffrf body {name}", "*NODE, NSET=NALL"]
    out += [f"{i + 1}, " + ", ".join(map(_NUMBER.format, (x, y, z))) for i, (x, y, z) in enumerate(nodes.tolist())]
    ordered = abaqus_cells(nodes, cells) + 1
    ids = np.arange(1, len(cells) + 1)
    seen = {}
    for region, tag in regions.items():
        elset = deck_name(region, "region name")
        if elset in seen.values():
            raise InputError("region name", region, f"clashes with '{next(k for k, v in seen.items() if v == elset)}' "
                             "in a case-insensitive deck; allowed: names that differ in more than case")
        seen[region] = elset
        mine = np.flatnonzero(cell_regions == tag)
        out.append(f"*ELEMENT, TYPE={kind}, ELSET={elset}")
        out += [", ".join(map(str, [i, *row])) for i, row in zip(ids[mine].tolist(), ordered[mine].tolist())]
    for set_name, members in node_sets.items():
        nset = deck_name(set_name, "interface name")
        if nset == "NALL":
            raise InputError("interface name", set_name, "is the deck's set of all nodes, NALL; allowed: another name")
        out.append(f"*NSET, NSET={nset}")
        out += _rows(np.sort(np.asarray(members)) + 1)
    for region, elset in seen.items():
        m = materials[region]
        out += [f"*MATERIAL, NAME={elset}", "*ELASTIC", _NUMBER.format(m["E"]) + ", " + _NUMBER.format(m["nu"]),
                "*DENSITY", _NUMBER.format(m["rho"]), f"*SOLID SECTION, ELSET={elset}, MATERIAL={elset}"]
    out += ["** model data only; a free-free check of the lowest 10 elastic modes appends, for example:",
            "** *STEP", "** *FREQUENCY", "** 16", "** *END STEP"]
    return "\n".join(out) + "\n"
