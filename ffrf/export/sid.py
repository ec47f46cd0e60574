"""A ROM as a Standard Input Data file (SID, ASCII), and such a file read back as a ROM.

SID (Wallrapp 1994, "Standardization of flexible body modeling in multibody system codes",
Mech. Struct. Mach. 22(3); Schwertassek & Wallrapp 1999, "Dynamik flexibler
Mehrkörpersysteme", §6.6) describes a modal body by Taylor matrices M(q) = M0 + Σ_j M1_j q_j
(order 0 or 1): `refmod` (mass, nelastq, ielastq), a `frame` of nodes (origin, phi, psi, AP)
and the body's mass invariants. No public SID file was found to check against (the sample
files ship with commercial tools), so the text layout is read from the structure these
sources give and from public readers of such files: `part` / `new modal` / ... / `end part`,
a Taylor block `<name>` with `order, nrow, ncol, nq, nqn, structure` (3 full, 2 symmetric: m0's
lower triangle only) then `m0( i, j) = v` and `m1( i, k, j) = v` (row i, mode k, column j;
welib's writer orders m1( i, j, k)), numbers in Fortran D notation, entries not written zero.

The terms, from the ROM's invariants (docs/rom-format.md: I3 = 1ᵀM_sΦ, P0 = XᵀM_sX,
P1[a,b,j] = ∫ρ x_a φ_bj, P2[a,b,k,l] = ∫ρ φ_ak φ_bl), r = x + Φq the deformed position, all
derived from the kinetic energy ½∫ρ |v + ω × r + Φq̇|² (A_j = P1[:,:,j], B_kl = P2[:,:,k,l]):

    mdCM  ∫ρ r              m0 = s0, m1_j = I3[:, j]
    J     ∫ρ (r·r I − r rᵀ)  m0 = tr(P0) I − P0, m1_j = 2 tr(A_j) I − A_j − A_jᵀ (about the origin)
    Ct    ∫ρ Φᵀ             m0 = I3ᵀ (order 0: no geometric stiffening)
    Cr    ∫ρ Φᵀ r̃ᵀ          row k: ∫ρ (r × φ_k)ᵀ: m0[k, c] = ε_cab A_k[a, b], m1_j[k, c] = ε_cab B_jk[a, b]
    Me, Ke, De              the ROM's M, K, D (structure 2)
    Gr    −2 ∫ρ r̃ φ̃_j       3 × 3m, columns 3j..3j+2: m0 = 2 tr(A_j) I − 2 A_jᵀ, m1_k = 2 tr(B_kj) I − 2 B_kjᵀ
    Ge    2 ∫ρ Φᵀ φ̃_jᵀ       m × 3m: [k, 3j + c] = 2 ε_cab B_jk[a, b]
    Oe    ∫ρ φ_kᵀ ω̃ω̃ r       m × 6 in ω1², ω2², ω3², ω1ω2, ω2ω3, ω3ω1 (our reading of Schwertassek &
                            Wallrapp (6.407)): Q_k[a,b] = ∫ρ φ_ak r_b, columns Q_aa − tr Q, Q_ab + Q_ba
    ksigma                  zero (no reference stresses)

Cr, J, Gr and Oe to order 1 (the mass-geometry terms, exact for the linear FFRF); so the file
carries every invariant, and the reader recovers P1 from J's m1 (its symmetric part) and Cr's
m0 (its skew part), P2 from Oe's m1 and Cr's m1.
Nodes 1..n are the ROM's FE nodes (psi zero: solid elements have no rotational DOFs), nodes
n+1.. the interfaces in the ROM's order (centre, Phi_t as phi, Phi_r as psi); SID names no
interfaces, so the reader takes them as a {name: node} map.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.files import atomic_path
from contracts.tensors import inertia, second_moments, skew

from .modal_rom import modal_rom

OE_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (2, 0))      # Oe's columns: ω_a ω_b
_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k], _EPS[_i, _k, _j] = 1.0, -1.0


def _d(v: float) -> str:
    return f"{v:.16E}".replace("E", "D")


def _taylor(name: str, m0: np.ndarray, m1: np.ndarray | None, structure: int = 3) -> list:
    """A Taylor block; m1 (nrow, ncol, nq) or None (order 0); zero entries not written."""
    nrow, ncol = m0.shape
    nq = 0 if m1 is None else m1.shape[2]
    out = [name, "   order     = " + ("0" if m1 is None else "1"), f"   nrow      = {nrow}", f"   ncol      = {ncol}",
           f"   nq        = {nq}", "   nqn       = 0", f"   structure = {structure}"]
    for i, j in zip(*np.nonzero(m0)):
        if structure != 2 or j <= i:
            out.append(f"   m0( {i + 1}, {j + 1}) = {_d(m0[i, j])}")
    if m1 is not None:
        for i, j, k in zip(*np.nonzero(m1)):
            out.append(f"   m1( {i + 1}, {k + 1}, {j + 1}) = {_d(m1[i, j, k])}")
    return out + [f"end {name}"]


def sid_terms(rom) -> dict:
    """{name: (m0, m1 or None, structure)} of the body's mass invariants (the table above)."""
    inv, m = rom.invariants, rom.n_modes
    I3, P0, A, B = (np.asarray(inv[k], float) for k in ("I3", "P0", "P1", "P2"))
    trA, trB = np.einsum("aaj->j", A), np.einsum("aakl->kl", B)
    eye = np.eye(3)
    J1 = 2 * trA[None, None, :] * eye[:, :, None] - A - A.transpose(1, 0, 2)
    Cr0 = np.einsum("cab,abk->kc", _EPS, A)
    Cr1 = np.einsum("cab,abjk->kcj", _EPS, B)
    Gr0 = (2 * trA[None, None, :] * eye[:, :, None] - 2 * A.transpose(1, 0, 2)).transpose(0, 2, 1).reshape(3, 3 * m)
    Gr1 = (2 * trB.T[None, None] * eye[:, :, None, None] - 2 * B.transpose(1, 0, 3, 2))   # [c, d, j, k]: B_kj
    Gr1 = Gr1.transpose(0, 2, 1, 3).reshape(3, 3 * m, m)
    Ge0 = 2 * np.einsum("cab,abjk->kjc", _EPS, B).reshape(m, 3 * m)
    Q0 = A.transpose(1, 0, 2)                                      # Q_k[a, b] = ∫ρ φ_ak x_b, (a, b, k)
    Q1 = B                                                         # ∂Q_k[a, b]/∂q_j = B_kj[a, b], (a, b, k, j)

    def oe(Q, trQ):
        cols = [Q[a, a] - trQ if a == b else Q[a, b] + Q[b, a] for a, b in OE_PAIRS]
        return np.stack(cols, axis=1)

    Oe0 = oe(Q0, np.einsum("aak->k", Q0))                          # (m, 6)
    Oe1 = oe(Q1, np.einsum("aakj->kj", Q1))                        # (m, 6, m)
    return {"mdCM": (np.asarray(inv["s0"], float)[:, None], I3[:, None, :], 3),
            "J": (inertia(P0), J1, 2), "Ct": (I3.T.copy(), None, 3), "Cr": (Cr0, Cr1, 3),
            "Me": (rom.M, None, 2), "Gr": (Gr0, Gr1, 3), "Ge": (Ge0, None, 3), "Oe": (Oe0, Oe1, 3),
            "ksigma": (np.zeros((m, 1)), None, 3), "Ke": (rom.K, None, 2), "De": (rom.D, None, 2)}


def sid_text(rom) -> str:
    n, m, names = rom.n_nodes, rom.n_modes, list(rom.interfaces)
    Phi = rom.modes.reshape(n, 3, m)
    out = [f"{n + len(names)} {m}  Geo_Stiff= no", "part", "new modal", "refmod", f"   mass    = {_d(rom.invariants['mass'])}",
           f"   nelastq = {m}"]
    out += [f"   ielastq({j + 1}) = Eigen Mode {j + 1:4d} : {f:.9g} Hz" for j, f in enumerate(rom.frequencies_hz)]
    out += ["end refmod", "new frame"]
    nodes = [(x, Phi[i], np.zeros((3, m))) for i, x in enumerate(rom.nodes)]
    nodes += [(rom.interfaces[k]["center"], rom.interfaces[k]["Phi_t"], rom.interfaces[k]["Phi_r"]) for k in names]
    for label, (x, phi, psi) in enumerate(nodes, start=1):
        ap1 = np.moveaxis(skew(psi.T), 0, 2) if m else np.zeros((3, 3, 0))
        out += [f"new node = {label}", "   rframe = body ref"]
        out += _taylor("origin", np.asarray(x, float)[:, None], phi[:, None, :]) + _taylor("phi", phi, None)
        out += _taylor("psi", psi, None) + _taylor("AP", np.eye(3), ap1) + ["end node"]
    out.append("end frame")
    for name, (m0, m1, structure) in sid_terms(rom).items():
        out += _taylor(name, np.asarray(m0, float), m1, structure)
    return "\n".join(out + ["end modal", "end part"]) + "\n"


def write_sid(path, rom) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(sid_text(rom))
    return Path(path)


# ---------------------------------------------------------------- reading

_ENTRY = re.compile(r"^(m0|m1)\(\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*(\d+)\s*)?\)\s*=\s*(\S+)$", re.I)
_KEY = re.compile(r"^(\w+)\s*=\s*(.*)$")


def _number(text: str, where: str) -> float:
    try:
        return float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise InputError(where, text, "is not a number") from None


def _parse_taylor(lines: list, i: int, name: str, where: str) -> tuple:
    """(m0, m1 or None, index after `end <name>`) of the Taylor block starting at line i."""
    head, m0e, m1e = {}, [], []
    while i < len(lines) and lines[i].lower() != f"end {name.lower()}":
        ln = lines[i]
        e = _ENTRY.match(ln)
        if e:
            (m0e if e[1].lower() == "m0" else m1e).append((int(e[2]), int(e[3]), e[4], _number(e[5], f"{where} {name}")))
        elif _KEY.match(ln):
            k, v = _KEY.match(ln).groups()
            head[k.lower()] = v
        i += 1
    if i == len(lines):
        raise InputError(where, name, f"has no 'end {name}'")
    try:
        order, nrow, ncol, nq, structure = (int(head[k]) for k in ("order", "nrow", "ncol", "nq", "structure"))
    except (KeyError, ValueError):
        raise InputError(f"{where} {name}", sorted(head), "allowed: a Taylor block with order, nrow, ncol, nq, "
                                                          "structure") from None
    m0 = np.zeros((nrow, ncol))
    for r, c, _, v in m0e:
        m0[r - 1, c - 1] = v
        if structure == 2:
            m0[c - 1, r - 1] = v
    m1 = np.zeros((nrow, ncol, nq)) if order >= 1 else None
    for r, k, c, v in m1e:
        if m1 is None or c is None:
            raise InputError(f"{where} {name}", f"m1({r}, {k}, ...)", "allowed: m1( row, mode, column) with order 1")
        m1[r - 1, int(c) - 1, k - 1] = v
    return m0, m1, i + 1


def _blocks(text: str, where: str) -> tuple[dict, list, dict]:
    """(refmod keys, nodes [{id, blocks}], the body's Taylor blocks {name: (m0, m1)})."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    refmod, nodes, body = {}, [], {}
    i, node = 0, None
    while i < len(lines):
        ln, low = lines[i], lines[i].lower()
        if low == "refmod":
            i += 1
            while i < len(lines) and lines[i].lower() != "end refmod":
                if _KEY.match(lines[i]):
                    k, v = _KEY.match(lines[i]).groups()
                    refmod[k.lower()] = v
                i += 1
        elif low.startswith("new node"):
            node = {"id": ln.split("=", 1)[1].strip(), "blocks": {}}
            nodes.append(node)
        elif low == "end node":
            node = None
        elif low in ("origin", "phi", "psi", "ap", "sigma") and node is not None:
            m0, m1, i = _parse_taylor(lines, i + 1, ln, where)
            node["blocks"][low] = (m0, m1)
            continue
        elif ln in ("mdCM", "J", "Ct", "Cr", "Me", "Gr", "Ge", "Oe", "ksigma", "Ke", "De"):
            m0, m1, i = _parse_taylor(lines, i + 1, ln, where)
            body[ln] = (m0, m1)
            continue
        i += 1
    return refmod, nodes, body


def read_sid(path, interfaces: dict | None = None):
    """The ROM (contracts.rom.ROM, checked) of the SID file at `path`; `interfaces` maps a name
    to a node id (those nodes become the ROM's interfaces, coupling "rigid", and leave its
    node list). Needs refmod, mdCM, J, Cr and Oe of order 1 (the inverse of the table above)
    and Me, Ke."""

    path, where = Path(path), str(path)
    try:
        raw = path.read_bytes()
        refmod, nodes, body = _blocks(raw.decode("utf-8"), where)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("SID file", where, f"cannot be read as text ({e})") from None
    try:
        m, mass = int(refmod["nelastq"]), _number(refmod["mass"], f"{where} refmod.mass")
    except (KeyError, ValueError):
        raise InputError(f"{where} refmod", sorted(refmod), "allowed: a refmod with mass and nelastq") from None
    for name in ("mdCM", "J", "Cr", "Oe", "Me", "Ke"):
        if name not in body:
            raise InputError(where, f"no {name}", "allowed: a SID file with mdCM, J, Cr, Oe (order 1), Me and Ke")
        if name in ("mdCM", "J", "Cr", "Oe") and body[name][1] is None:
            raise InputError(f"{where} {name}", "order 0", "allowed: order 1 (the elastic mass coupling)")
    (s0, I3), (J0, J1), (Cr0, Cr1), (_, Oe1) = (body[k] for k in ("mdCM", "J", "Cr", "Oe"))
    I3 = I3[:, 0, :]
    S = np.einsum("j,ab->abj", np.einsum("aaj->j", J1) / 4, np.eye(3)) - J1 / 2          # sym(A_j)
    A = S + 0.5 * np.einsum("cab,jc->abj", _EPS, Cr0)                                   # + skew(A_j)
    P2 = np.zeros((3, 3, m, m))                                    # Oe1[k, col, j] -> B_kj
    d = Oe1[:, :3, :]                                              # Q_aa − tr Q, (k, a, j)
    trQ = -d.sum(axis=1) / 2
    for a in range(3):
        P2[a, a] = d[:, a, :] + trQ
    for col, (a, b) in enumerate(OE_PAIRS[3:], start=3):
        P2[a, b] = P2[b, a] = Oe1[:, col, :] / 2
    P2 += -0.5 * np.einsum("cab,kcj->abkj", _EPS, Cr1)             # the skew part in (a, b)
    P0 = second_moments(J0)
    chosen = {str(v) for v in (interfaces or {}).values()}
    ids = [nd["id"] for nd in nodes]
    for name, v in (interfaces or {}).items():
        if str(v) not in ids:
            raise InputError("interface", f"{name}={v}", f"no node of that id in {where}")
    rows = [nd for nd in nodes if nd["id"] not in chosen]
    x = np.array([nd["blocks"]["origin"][0][:, 0] for nd in rows]).reshape(-1, 3)
    modes = np.array([nd["blocks"]["phi"][0] for nd in rows]).reshape(-1, m)
    itfs = {}
    for name, v in (interfaces or {}).items():
        nd = nodes[ids.index(str(v))]
        itfs[name] = {"center": nd["blocks"]["origin"][0][:, 0], "coupling": "rigid", "Phi_t": nd["blocks"]["phi"][0],
                      "Phi_r": nd["blocks"]["psi"][0] if "psi" in nd["blocks"] else np.zeros((3, m))}
    M, K = body["Me"][0], body["Ke"][0]
    D = body["De"][0] if "De" in body else np.zeros((m, m))
    com = s0[:, 0] / mass
    J_c = J0 - inertia(mass * np.outer(com, com))                    # Steiner: the point mass at the centre
    return modal_rom(path, raw, "SID file", f"the body reference frame of SID file {path.name}", x,
                     modes.reshape(3 * len(rows), m), K, M, D,
                     {"mass": mass, "s0": s0[:, 0], "I3": I3, "P0": P0, "P1": A, "P2": P2}, itfs,
                     {"mass": mass, "center_of_mass": com, "inertia": J_c}, "Me")
