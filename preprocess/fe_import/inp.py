"""The mesh of an Abaqus / CalculiX input deck (.inp): node coordinates, solid elements and node
sets, by node label, and the isotropic elastic material and density its solid sections use
(*MATERIAL, *ELASTIC, *DENSITY, *SOLID SECTION). Both codes share the keyword format (Abaqus
Keywords Reference: *NODE, *ELEMENT, *NSET; CalculiX 2.20 manual, section 6 "Input deck
format"): a keyword line starts with '*', parameters follow it comma-separated, data lines
follow the keyword line, '**' starts a comment; an element with more nodes than fit a data line
continues on the next line.

meshio 5.0 (Debian 12) reads these decks too, but numbers nodes by their place in the file:
the matrices name nodes by label, so this reader keeps the labels.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from contracts.errors import InputError

# solid continuum elements: type name (with Abaqus's hybrid/reduced/modified/incompatible
# suffixes H, R, M, I, T) -> nodes per element
SOLID_TYPES = {"C3D4": 4, "C3D10": 10, "C3D8": 8, "C3D20": 20}
_TYPE = re.compile(r"(C3D(?:4|10|8|20))[HRMIT]*\Z")


@dataclass
class Deck:
    labels: np.ndarray               # (n,) node labels, ascending
    coords: np.ndarray               # (n, 3) in the deck's length unit
    elements: dict                   # base type ("C3D10", ...) -> (k, nodes per element) node labels
    nsets: dict                      # node set name -> node labels
    elastic: dict = field(default_factory=dict)     # material name -> (E, nu), or why not isotropic
    sections: list = field(default_factory=list)    # the materials of the *SOLID SECTION lines
    density: float | None = None     # the one density of the body's material, if the file states it


def _keyword(line: str) -> tuple[str, dict]:
    """'*Element, type=C3D10, elset=E' -> ('ELEMENT', {'TYPE': 'C3D10', 'ELSET': 'E'})."""
    parts = [p.strip() for p in line[1:].split(",")]
    params = {}
    for p in parts[1:]:
        if p:
            key, _, value = p.partition("=")
            params[key.strip().upper()] = value.strip()
    return parts[0].upper(), params


def _numbers(tokens: list, where: str, line_no: int, kind=float) -> list:
    try:
        return [kind(t) for t in tokens]
    except ValueError:
        raise InputError(where, f"line {line_no}", f"is not a list of numbers: {' '.join(tokens)[:60]}") from None


def parse_deck(text: str, where: str) -> Deck:
    """The deck's nodes, solid elements and node sets; `where` names the file in errors."""
    nodes, elements, nsets, elastic, sections, density = {}, {}, {}, {}, [], {}
    block, params, pending, instances, material = None, {}, [], 0, None
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("**"):
            continue
        if line.startswith("*"):
            block, params = _keyword(line)
            pending = []
            if block == "INSTANCE":
                instances += 1
                if instances > 1:
                    raise InputError(where, f"line {line_no}", "an assembly of several instances; allowed: one "
                                     "part instance (export the body's part on its own)")
            elif block == "ELEMENT":
                base = _TYPE.match(params.get("TYPE", "").upper())
                if not base:
                    raise InputError(where, params.get("TYPE"), f"element type on line {line_no}; allowed: solid "
                                     f"{', '.join(SOLID_TYPES)} (and their H, R, M, I variants)")
                block = ("ELEMENT", base.group(1))
            elif block == "NSET":
                nsets.setdefault(params.get("NSET", ""), [])
            elif block == "MATERIAL":
                material = params.get("NAME", "").upper()
            elif block == "ELASTIC" and material is not None:
                kind = params.get("TYPE", "ISOTROPIC").upper()
                elastic[material] = [] if kind == "ISOTROPIC" else f"*ELASTIC, TYPE={kind}"
            elif block == "DENSITY" and material is not None:
                density[material] = []
            elif block == "SOLID SECTION":
                sections.append(params.get("MATERIAL", "").upper())
            if block == "NODE" and "NSET" in params:
                nsets.setdefault(params["NSET"], [])
            continue
        tokens = [t for t in (s.strip() for s in line.split(",")) if t]
        if block == "NODE":
            values = _numbers(tokens, where, line_no)
            label = int(values[0])
            nodes[label] = (values[1:] + [0.0, 0.0, 0.0])[:3]
            if "NSET" in params:
                nsets[params["NSET"]].append(label)
        elif isinstance(block, tuple):
            pending += _numbers(tokens, where, line_no, int)
            per = SOLID_TYPES[block[1]]
            if len(pending) >= per + 1:
                if len(pending) != per + 1:
                    raise InputError(where, f"line {line_no}", f"element {pending[0]} has {len(pending) - 1} nodes; "
                                     f"allowed: {per} for {block[1]}")
                elements.setdefault(block[1], []).append(pending[1:])
                pending = []
        elif block == "ELASTIC" and isinstance(elastic.get(material), list):
            elastic[material].append(_numbers(tokens, where, line_no))
        elif block == "DENSITY" and material is not None:
            density[material].append(_numbers(tokens, where, line_no))
        elif block == "NSET":
            name = params.get("NSET", "")
            if "GENERATE" in params:
                first, last, step = (_numbers(tokens, where, line_no, int) + [1])[:3]
                nsets[name] += list(range(first, last + 1, step))
            else:                          # labels, or names of sets defined before
                for t in tokens:
                    nsets[name] += nsets[t] if t in nsets else _numbers([t], where, line_no, int)
    if not nodes:
        raise InputError(where, "no *NODE", "the deck defines no nodes; allowed: a deck with *NODE and *ELEMENT")
    if not elements:
        raise InputError(where, "no *ELEMENT", "the deck defines no solid elements")
    labels = np.array(sorted(nodes), dtype=np.int64)
    used = set(sections)
    rho = density.get(next(iter(used)), []) if len(used) == 1 else []    # one material, one data line
    return Deck(labels, np.array([nodes[k] for k in labels], dtype=float),
                {t: np.array(c, dtype=np.int64) for t, c in elements.items()},
                {k: np.unique(np.array(v, dtype=np.int64)) for k, v in nsets.items() if k},
                {k: _isotropic(v) for k, v in elastic.items()}, sections,
                float(rho[0][0]) if len(rho) == 1 and rho[0] else None)


def _isotropic(lines):
    """(E, nu) of an isotropic *ELASTIC block of one data line, else why it is not one."""
    if isinstance(lines, str):
        return lines
    if len(lines) != 1 or len(lines[0]) < 2:
        return f"*ELASTIC with {len(lines)} data lines (temperature dependent)"
    return float(lines[0][0]), float(lines[0][1])


def deck_material(deck: Deck) -> tuple | str | None:
    """(E, nu) of the one isotropic material of the deck's solid sections; why not, when its
    sections use several or one that is not isotropic; None when it states none."""
    used = sorted(set(deck.sections))
    if not used:
        return None
    if len(used) > 1:
        return f"its solid sections use {len(used)} materials ({', '.join(used)})"
    value = deck.elastic.get(used[0])
    return f"material {used[0]} has no *ELASTIC" if value is None else value
