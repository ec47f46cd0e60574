"""A ROM as an MBDyn modal element's FEM file (.fem), and such a file read back as a ROM.

The format is the MBDyn input manual's, appendix "Modal Element Data", section "FEM File
Format" (manual/input/modal-fem-format.tex of MBDyn 1.7): plain text, each record opened by a
line `** RECORD GROUP <n>, <comment>`, other lines starting with `**` comments, numbers
separated by blanks, a record's size set by the header:

     1  header: REV NNODES NNORMAL NATTACHED NCONSTRAINT NREJECTED
        (modes = NNORMAL + NATTACHED + NCONSTRAINT - NREJECTED)
     2  the NNODES node labels (any text without blanks)
     3, 4  initial modal displacements, velocities (optional, zero if omitted)
     5, 6, 7  the nodes' X, Y, Z (the modal node's frame)
     8  per mode, per node: X Y Z RX RY RZ (displacement and linearised rotation)
     9, 10  generalized mass and stiffness matrices, NMODES x NMODES
    11  per node, the diagonal of the lumped mass matrix: X Y Z RX RY RZ (Y, Z equal to X)
    12  global inertia: mass, the centre of mass, the 3 x 3 inertia about it (optional)
    13  generalized damping matrix (optional; MBDyn 1.5.3 and later)

MBDyn computes the modal element's inertia invariants from record 11 (lumped nodal masses,
and the modes at the nodes), and takes the rigid-body ones (mass, first moment, inertia)
from record 12 when given (manual, same section). There is no record for the consistent-mass
invariants themselves, so what ffrf writes (docs/rom-format.md, "ROMs in other tools"):

- nodes 1..n: the FE nodes, in the ROM's order, their modes with zero rotations (solid
  elements have no rotational DOFs), record 11 their row-sum lumped masses m_i = (M_s 1)_i.
  Since M_s is symmetric, Σ m_i = 1ᵀM_s1, Σ m_i x_i = Xᵀ M_s 1 and Σ m_i Φ_i = 1ᵀ M_s Φ: mass,
  first moment and I3 are exact; P0, P1, P2 are the lumped approximations (for quadratic
  tetrahedra the corner nodes' row sums are negative, the totals still exact).
- nodes `interface.<name>`: each interface's centre, its rigid-fit motion (Phi_t, Phi_r) as
  the node's displacement and rotation, no mass: MBDyn's joints attach to these.
- record 12 the ROM's exact mass properties; record 13 the ROM's D.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.files import atomic_path
from contracts.tensors import inertia, second_moments

from .modal_rom import modal_rom

INTERFACE = "interface."            # label prefix of an interface node
REQUIRED = (1, 2, 5, 6, 7, 8, 9, 10)
LUMPED_RTOL = 1e-12                 # record 11's Y and Z masses against X (the manual: equal)
_RECORD = re.compile(r"\*\*\s*RECORD GROUP\s+(\d+)", re.I)


def _numbers(a) -> str:
    return " ".join(f"{v:.16e}" for v in np.ravel(a))


def fem_text(rom, nodal_masses: np.ndarray) -> str:
    """The FEM file of `rom` (contracts.rom.ROM with modes; nodal_masses (n,): 1ᵀ M_s)."""
    n, m = rom.n_nodes, rom.n_modes
    names = list(rom.interfaces)
    labels = [str(i + 1) for i in range(n)] + [INTERFACE + k for k in names]
    xyz = np.vstack([rom.nodes] + [rom.interfaces[k]["center"][None, :] for k in names])
    shapes = np.zeros((m, len(labels), 6))
    shapes[:, :n, :3] = rom.modes.reshape(n, 3, m).transpose(2, 0, 1)
    for i, k in enumerate(names):
        shapes[:, n + i, :3] = rom.interfaces[k]["Phi_t"].T
        shapes[:, n + i, 3:] = rom.interfaces[k]["Phi_r"].T
    lumped = np.zeros((len(labels), 6))
    lumped[:n, :3] = np.asarray(nodal_masses, float)[:, None]
    mp = rom.mass_properties
    out = [f"** MBDyn MODAL DATA FILE written by ffrf: body {rom.name}, ROM input hash {rom.input_hash[:12]}",
           f"** SI units (m, kg, s); {rom.method} modes; nodes 1..{n} the FE nodes, {INTERFACE}<name> the interfaces",
           "** RECORD GROUP 1, HEADER", "**   REVISION, NODES, NORMAL, ATTACHMENT, CONSTRAINT, REJECTED MODES",
           f"REV0 {len(labels)} {m} 0 0 0",
           "** RECORD GROUP 2, FINITE ELEMENT NODE LIST", " ".join(labels),
           "** RECORD GROUP 3, INITIAL MODAL DISPLACEMENTS", _numbers(np.zeros(m)),
           "** RECORD GROUP 4, INITIAL MODAL VELOCITIES", _numbers(np.zeros(m))]
    for g, axis in ((5, "X"), (6, "Y"), (7, "Z")):
        out += [f"** RECORD GROUP {g}, NODAL {axis} COORDINATES"] + [f"{v:.16e}" for v in xyz[:, g - 5]]
    out.append("** RECORD GROUP 8, MODE SHAPES")
    for j in range(m):
        out += [f"**    NORMAL MODE SHAPE #  {j + 1}"] + [_numbers(row) for row in shapes[j]]
    for g, what, A in ((9, "MODAL MASS MATRIX", rom.M), (10, "MODAL STIFFNESS MATRIX", rom.K)):
        out += [f"** RECORD GROUP {g}, {what}"] + [_numbers(row) for row in A]
    out += ["** RECORD GROUP 11, DIAGONAL OF LUMPED MASS MATRIX"] + [_numbers(row) for row in lumped]
    out += ["** RECORD GROUP 12, GLOBAL INERTIA PROPERTIES", _numbers([mp["mass"]]), _numbers(mp["center_of_mass"])]
    out += [_numbers(row) for row in mp["inertia"]]
    out += ["** RECORD GROUP 13, MODAL DAMPING MATRIX"] + [_numbers(row) for row in rom.D]
    return "\n".join(out) + "\n"


def write_fem(path, rom, nodal_masses) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(fem_text(rom, nodal_masses))
    return Path(path)


# ---------------------------------------------------------------- reading

def _records(text: str, where: str) -> dict:
    """{record number: its lines}; comment lines (`**`) kept in record 8, which they split."""
    records, current = {}, None
    for line in text.splitlines():
        hit = _RECORD.match(line.strip())
        if hit:
            current = int(hit[1])
            if current in records:
                raise InputError(where, f"RECORD GROUP {current}", "appears twice; allowed: each record once")
            records[current] = []
        elif current is not None and line.strip() and (current == 8 or not line.lstrip().startswith("**")):
            records[current].append(line.strip())
    missing = [g for g in REQUIRED if g not in records]
    if missing:
        raise InputError(where, f"no RECORD GROUP {missing[0]}", "allowed: an MBDyn FEM file with records 1, 2 "
                                                                  "and 5 to 10 (MBDyn input manual, FEM File Format)")
    return records


def _floats(lines: list, count: int, where: str, group: int) -> np.ndarray:
    tokens = " ".join(ln for ln in lines if not ln.startswith("**")).replace("D", "E").replace("d", "e").split()
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise InputError(f"{where} RECORD GROUP {group}", bad, "is not a number") from None
    if len(values) != count or not np.isfinite(values).all():
        raise InputError(f"{where} RECORD GROUP {group}", f"{len(values)} numbers",
                         f"allowed: {count} finite numbers (the counts of RECORD GROUP 1)")
    return values


def _is_float(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


def read_fem(path, interfaces: dict | None = None):
    """The ROM (contracts.rom.ROM, checked) of the MBDyn FEM file at `path`. Nodes labelled by
    integers are the ROM's nodes (translations; their rotations and rotational inertia drop
    out of the modes and invariants); nodes labelled `interface.<name>`, or other text, and the
    nodes `interfaces` maps a name to (by label), become interfaces (centre, Phi_t, Phi_r;
    coupling "rigid": the motion of that node). Invariants: I3, P1, P2 from record 11's masses
    at the ROM's nodes; mass, first moment and P0 from record 12 when given, else from record
    11 (rotational inertia included)."""
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("MBDyn FEM file", where, f"cannot be read as text ({e})") from None
    rec = _records(text, where)
    head = " ".join(rec[1]).split()
    try:
        n, counts = int(head[1]), [int(t) for t in head[2:6]]
    except (IndexError, ValueError):
        raise InputError(f"{where} RECORD GROUP 1", " ".join(head)[:60], "allowed: REV NNODES NNORMAL NATTACHED "
                                                                         "NCONSTRAINT NREJECTED") from None
    m = counts[0] + counts[1] + counts[2] - counts[3]
    if n < 1 or m < 1:
        raise InputError(f"{where} RECORD GROUP 1", " ".join(head), "allowed: at least one node and one mode")
    labels = " ".join(rec[2]).split()
    if len(labels) != n or len(set(labels)) != n:
        raise InputError(f"{where} RECORD GROUP 2", f"{len(labels)} labels ({len(set(labels))} distinct)",
                         f"allowed: {n} distinct labels (NNODES of RECORD GROUP 1)")
    xyz = np.column_stack([_floats(rec[g], n, where, g) for g in (5, 6, 7)])
    shapes = _floats(rec[8], 6 * n * m, where, 8).reshape(m, n, 6)
    M, K = (_floats(rec[g], m * m, where, g).reshape(m, m) for g in (9, 10))
    D = _floats(rec[13], m * m, where, 13).reshape(m, m) if 13 in rec else np.zeros((m, m))
    lumped = _floats(rec[11], 6 * n, where, 11).reshape(n, 6) if 11 in rec else np.zeros((n, 6))
    if np.abs(lumped[:, 1:3] - lumped[:, :1]).max() > LUMPED_RTOL * max(np.abs(lumped[:, :3]).max(), 1e-300):
        i = int(np.argmax(np.abs(lumped[:, 1:3] - lumped[:, :1]).max(axis=1)))
        raise InputError(f"{where} RECORD GROUP 11", f"node {labels[i]}: {lumped[i, :3].tolist()}",
                         "allowed: the Y and Z masses equal to X (MBDyn input manual)")
    if 11 not in rec and 12 not in rec:
        raise InputError(where, "no RECORD GROUP 11 or 12", "allowed: a file with the body's inertia (lumped nodal "
                                                             "masses, or the global inertia properties)")
    numeric = np.array([lab.lstrip("+-").isdigit() for lab in labels])
    keep = np.flatnonzero(numeric)
    x, w = xyz[keep], lumped[keep, 0]
    Phi = shapes[:, keep, :3].transpose(1, 2, 0)                           # (nodes, 3, m)
    I3 = np.einsum("i,iaj->aj", w, Phi)
    P1 = np.einsum("i,ia,ibj->abj", w, x, Phi)
    P2 = np.einsum("i,iak,ibl->abkl", w, Phi, Phi)
    if 12 in rec:
        g12 = _floats(rec[12], 13, where, 12)
        mass, com, J = g12[0], g12[1:4], g12[4:].reshape(3, 3)
    else:
        mass = lumped[:, 0].sum()
        com = lumped[:, 0] @ xyz / mass if mass > 0 else np.zeros(3)
        r = xyz - com
        J = np.einsum("i,ab->ab", lumped[:, 0] * (r * r).sum(axis=1), np.eye(3)) \
            - np.einsum("i,ia,ib->ab", lumped[:, 0], r, r) + np.diag(lumped[:, 3:].sum(axis=0))
    if not mass > 0:
        raise InputError(f"{where} RECORD GROUP {12 if 12 in rec else 11}", float(mass), "allowed: a total mass > 0")
    J_origin = J + inertia(mass * np.outer(com, com))                # Steiner: the point mass at the centre
    P0 = second_moments(J_origin)
    itfs = {lab[len(INTERFACE):] if lab.startswith(INTERFACE) else lab: i
            for i, lab in enumerate(labels) if not numeric[i]}
    for name, label in (interfaces or {}).items():
        if str(label) not in labels:
            raise InputError("interface", f"{name}={label}", f"no node of that label in {where}")
        itfs[name] = labels.index(str(label))
    return modal_rom(path, raw, "MBDyn FEM file", f"the FEM frame of MBDyn FEM file {path.name}", x,
                     Phi.reshape(3 * len(keep), m), K, M, D,
                     {"mass": float(mass), "s0": mass * com, "I3": I3, "P0": P0, "P1": P1, "P2": P2},
                     {k: {"center": xyz[i], "coupling": "rigid", "Phi_t": shapes[:, i, :3].T.copy(),
                          "Phi_r": shapes[:, i, 3:].T.copy()} for k, i in itfs.items()},
                     {"mass": float(mass), "center_of_mass": com, "inertia": J}, "RECORD GROUP 9")
