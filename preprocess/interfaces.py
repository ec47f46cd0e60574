"""Interface node sets: the nodes of a joint attachment region, chosen as the scene says.

An interface keeps its center and coupling; the reduce stage condenses it to a 6-dof point
(rigid: RBE2-like, average: RBE3-like).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from contracts.errors import InputError


@dataclass
class Interface:
    name: str
    nodes: np.ndarray            # node indices (into the body's node coordinates)
    center: np.ndarray           # (3,) geometry frame, m
    coupling: str                # "rigid" | "average"


def select_within(X: np.ndarray, center, radius: float) -> np.ndarray:
    return np.flatnonzero(np.linalg.norm(X - np.asarray(center), axis=1) <= radius)


def select_plane(X: np.ndarray, point, normal, tol: float) -> np.ndarray:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return np.flatnonzero(np.abs((X - np.asarray(point)) @ n) <= tol)


def select_points(X: np.ndarray, points: np.ndarray, tol: float) -> np.ndarray:
    """Nodes that coincide (within tol) with given points, e.g. a gmsh physical group's nodes."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    dist, idx = cKDTree(X).query(points, distance_upper_bound=tol)
    return np.unique(idx[np.isfinite(dist)])


def select_interfaces(X: np.ndarray, specs: dict, group_points: dict, where: str,
                      node_sets: dict | None = None) -> dict[str, Interface]:
    """Apply each interface's `select` to the node coordinates; an empty selection is an error.

    `group_points` maps a surface physical group name to the coordinates of its mesh nodes;
    `node_sets` an imported model's node set name to its node indices."""
    size = float(np.linalg.norm(X.max(0) - X.min(0)))
    tol = 1e-9 * size                              # round-off of node coordinates, not a modelling choice
    out = {}
    for name, spec in specs.items():
        sel, field = spec["select"], f"{where}.interfaces.{name}.select"
        if "within" in sel:
            nodes = select_within(X, spec["center"], sel["within"])
            value = sel["within"]
        elif "plane" in sel:
            nodes = select_plane(X, sel["plane"]["point"], sel["plane"]["normal"], tol)
            value = sel["plane"]
        elif "nset" in sel:
            value, sets = sel["nset"], node_sets or {}
            if value not in sets:
                raise InputError(f"{field}.nset", value, "no such node set; allowed: "
                                 + (", ".join(sorted(sets)) or "none (the model's .inp has no *NSET)"))
            nodes = sets[value]
        else:
            value = sel["group"]
            if value not in group_points:
                raise InputError(f"{field}.group", value, "no such surface physical group; allowed: "
                                 + (", ".join(sorted(group_points)) or "none (the geometry names no surfaces)"))
            nodes = select_points(X, group_points[value], tol)
        if len(nodes) == 0:
            raise InputError(field, value, f"selects no nodes (center {spec['center']}); widen the selection")
        out[name] = Interface(name, nodes.astype(np.int64), np.asarray(spec["center"], float), spec["coupling"])
    return out
