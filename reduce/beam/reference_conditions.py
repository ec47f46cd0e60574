"""Reference conditions of a beam model (seed eq. 17–19): q̄_f = B2 q_f, and its rigid motions.

Each condition holds one combination of one node's nodal coordinates at zero, e.g. the axial
and transverse displacement at A and the transverse displacement at B of the seed's
slider-crank rod. B2 spans the remaining coordinates: Boolean (columns of the identity) where
the conditions pick coordinates, a per-node null-space basis where they are oblique (a
pinned–sliding rod whose chord is not along a body axis). The conditions must remove exactly
the rigid-body motions (3 planar, 6 spatial): fewer leave rigid motion in the elastic field,
more constrain the deformation itself.

Named sets (`reference_conditions`):
  "clamped"         every coordinate of the start node
  "pinned-sliding"  start: translations (spatial: and the twist about the chord); end: the
                    translations across the chord (the seed's slider-crank rod)
  "free"            none: modes M-orthogonal to the rigid motions, frame at the centre of mass
or given as fixed nodal coordinates, `reduction.fix = { start = ["x", "y"], end = ["y"] }`, at
"start", "end" or "node<i>" (element-end node i), components of the body frame.
"""
from __future__ import annotations

import json

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from contracts.errors import InputError
from preprocess.beam import BeamModel

COMPONENTS = {"planar": ("x", "y", "rz"), "spatial": ("x", "y", "z", "rx", "ry", "rz")}
RIGID_MOTIONS = {"planar": 3, "spatial": 6}


def fixed_coordinates_matrix(n_dofs: int, fixed) -> np.ndarray:
    """B2 of eq. 18 when the conditions fix nodal coordinates `fixed` (indices): the columns of
    the identity of the other coordinates; (n_dofs, n_dofs − len(fixed))."""
    free = np.setdiff1d(np.arange(n_dofs), np.asarray(fixed, dtype=np.int64))
    B2 = np.zeros((n_dofs, len(free)))
    B2[free, np.arange(len(free))] = 1.0
    return B2


def reference_matrix(n_dofs: int, dofs_per_node: int, conditions: list) -> sp.csr_matrix:
    """B2 (eq. 18) for `conditions`: a list of (node, row over that node's coordinates)."""
    by_node = {}
    for node, row in conditions:
        by_node.setdefault(int(node), []).append(np.asarray(row, float))
    c = 0
    rows_i, cols_i, vals = [], [], []
    for node in range(n_dofs // dofs_per_node):
        base = node * dofs_per_node
        G = np.array(by_node.get(node, np.zeros((0, dofs_per_node)))).reshape(-1, dofs_per_node)
        if len(G) == 0:
            Z = np.eye(dofs_per_node)
        elif np.all(np.isin(G, (0.0, 1.0))) and np.all(G.sum(axis=1) == 1):   # picks coordinates
            Z = np.eye(dofs_per_node)[:, np.flatnonzero(G.sum(axis=0) == 0)]
        else:
            Z = la.null_space(G)
        Z[np.abs(Z) < 1e-15] = 0.0
        r, k = np.nonzero(Z)
        rows_i.append(base + r)
        cols_i.append(c + k)
        vals.append(Z[r, k])
        c += Z.shape[1]
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
                         shape=(n_dofs, c))


def rigid_modes(kind: str, nodes, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Nodal coordinates of the rigid motions: translations, then (small) rotations about
    `origin` (u = ω × (x − origin), θ = ω); (N, 3) planar, (N, 6) spatial."""
    X = np.asarray(nodes, float) - np.asarray(origin, float)
    n = len(X)
    if kind == "planar":
        R = np.zeros((n, 3, 3))
        R[:, 0, 0] = R[:, 1, 1] = 1.0
        R[:, 0, 2], R[:, 1, 2], R[:, 2, 2] = -X[:, 1], X[:, 0], 1.0
        return R.reshape(3 * n, 3)
    R = np.zeros((n, 6, 6))
    for j in range(3):
        e = np.eye(3)[j]
        R[:, j, j] = 1.0
        R[:, :3, 3 + j] = np.cross(e, X)
        R[:, 3 + j, 3 + j] = 1.0
    return R.reshape(6 * n, 6)


def translated(q, kind: str, nodes, shift) -> np.ndarray:
    """Nodal coordinates q moved rigidly by `shift` (planar: its x, y), e.g. q0 about a new origin
    o = q0 translated by −o."""
    n = 2 if kind == "planar" else 3
    return np.asarray(q, float) + rigid_modes(kind, nodes)[:, :n] @ np.asarray(shift, float)[:n]


def _transverse(d):
    """Two unit vectors across the chord direction d (the first in the x–y plane when possible)."""
    n1 = np.cross([0.0, 0.0, 1.0], d)
    n1 = n1 / np.linalg.norm(n1) if np.linalg.norm(n1) > 1e-9 else np.array([0.0, 1.0, 0.0])
    return n1, np.cross(d, n1)


def _row(kind: str, vector, rotation: bool):
    """A condition on one node: a translation (or rotation) component along `vector`."""
    d = 3 if kind == "planar" else 6
    r = np.zeros(d)
    v = np.asarray(vector, float)
    if kind == "planar":
        if rotation:
            r[2] = v[2]
        else:
            r[:2] = v[:2]
    elif rotation:
        r[3:] = v
    else:
        r[:3] = v
    r[np.abs(r) < 1e-14] = 0.0
    return r


def _label(v, rotation: bool):
    """A component name when `v` is a body axis, else None."""
    for k, axis in enumerate(np.eye(3)):
        if np.allclose(np.abs(v), axis, atol=1e-12):
            return ("r" if rotation else "") + "xyz"[k]
    return None


def named_conditions(kind: str, nodes, vertex_nodes, name: str):
    """(conditions [(node, row)], components {point: [labels]}, description) of a named set."""
    start, end = int(vertex_nodes[0]), int(vertex_nodes[-1])
    comps = COMPONENTS[kind]
    if name == "free":
        return [], {}, "free-free: modes M-orthogonal to the rigid motions (mean axes), frame at the " \
                       "centre of mass, geometry axes"
    if name == "clamped":
        conds = [(start, np.eye(len(comps))[k]) for k in range(len(comps))]
        return conds, {"start": list(comps)}, "clamped at the start (every nodal coordinate of the " \
                                               "start node, seed eq. 18), geometry origin and axes"
    d = nodes[end] - nodes[start]
    d = d / np.linalg.norm(d)
    n1, n2 = _transverse(d)
    transl = [np.eye(3)[k] for k in range(2 if kind == "planar" else 3)]
    across = [n1] if kind == "planar" else [n1, n2]
    conds = [(start, _row(kind, v, False)) for v in transl]
    labels = {"start": [_label(v, False) for v in transl], "end": [_label(v, False) for v in across]}
    if kind == "spatial":
        conds.append((start, _row(kind, d, True)))
        labels["start"].append(_label(d, True))
    conds += [(end, _row(kind, v, False)) for v in across]
    text = (f"pinned-sliding (seed eq. 18): translations at the start{', twist about the chord' if kind == 'spatial' else ''}"
            f" and the translations across the chord d = {np.round(d, 6).tolist()} at the end held at zero; "
            "geometry origin and axes")
    labels = {k: [c for c in v if c is not None] for k, v in labels.items()}
    return conds, labels, text


def fixed_conditions(kind: str, vertex_nodes, n_nodes: int, fix: dict, where: str):
    """(conditions, components, description) of `reduction.fix`: point -> components."""
    comps = COMPONENTS[kind]
    conds = []
    for point, cs in fix.items():
        if point == "start":
            node = int(vertex_nodes[0])
        elif point == "end":
            node = int(vertex_nodes[-1])
        elif point.startswith("node") and point[4:].isdigit() and int(point[4:]) < n_nodes:
            node = int(point[4:])
        else:
            raise InputError(f"{where}.{point}", point, f"allowed: start, end, node0 … node{n_nodes - 1}")
        bad = [c for c in cs if c not in comps]
        if bad or len(set(cs)) != len(cs):
            raise InputError(f"{where}.{point}", cs, f"components must be distinct, from: {', '.join(comps)} "
                             f"({kind} beam element)")
        conds += [(node, np.eye(len(comps))[comps.index(c)]) for c in cs]
    return conds, {k: list(v) for k, v in fix.items()}, \
        "reference conditions " + json.dumps(fix) + " (fixed nodal coordinates, seed eq. 18), geometry origin and axes"


def check_conditions(kind: str, conditions: list, R: np.ndarray, dofs_per_node: int, where: str, shown):
    """Refuse conditions that leave rigid motion in the elastic field or over-fix."""
    nr = RIGID_MOTIONS[kind]
    if not conditions:
        return
    G = np.array([row @ R[node * dofs_per_node:(node + 1) * dofs_per_node] for node, row in conditions])
    s = np.linalg.svd(G, compute_uv=False)
    rank = int(np.sum(s > 1e-10 * max(1.0, s.max(initial=0.0))))
    if rank < nr:
        raise InputError(where, shown, f"leaves {nr - rank} rigid-body motion(s) in the elastic field; "
                         f"fix more coordinates so that none of the {nr} rigid motions is left")
    if len(conditions) > nr:
        raise InputError(where, shown, f"over-fixes: {len(conditions)} conditions where {nr} remove the rigid "
                         "motions; the extra ones would constrain the deformation itself")


def scene_conditions(b: dict, model: BeamModel, where: str):
    """(free, conditions, components, description) of scene body `b`: its named
    `reference_conditions` or its `reduction.fix` on `model`,
    checked to remove exactly the rigid motions."""
    red = b["reduction"]
    rc, fix = b.get("reference_conditions"), red.get("fix")
    if red["method"] == "free-free":
        if rc not in (None, "free") or fix:
            raise InputError(f"{where}.reduction.method", "free-free",
                             "a free-free beam has no reference conditions; drop reference_conditions / fix")
        rc = "free"
    if rc is not None and fix:
        raise InputError(f"{where}.reduction.fix", fix, f"give either reference_conditions = '{rc}' or "
                         "reduction.fix, not both")
    if rc is None and not fix:
        raise InputError(f"{where}.reference_conditions", None, "a beam needs reference conditions: 'clamped', "
                         "'pinned-sliding', 'free', or reduction.fix = { start = [...], end = [...] }")
    if fix:
        conds, comps, text = fixed_conditions(model.kind, model.vertex_nodes, len(model.nodes), fix,
                                              f"{where}.reduction.fix")
        shown, field = fix, f"{where}.reduction.fix"
    else:
        conds, comps, text = named_conditions(model.kind, model.nodes, model.vertex_nodes, rc)
        shown, field = rc, f"{where}.reference_conditions"
    check_conditions(model.kind, conds, rigid_modes(model.kind, model.nodes), model.dofs_per_node, field, shown)
    return rc == "free", conds, comps, text
