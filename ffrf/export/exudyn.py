"""A ROM for Exudyn's ObjectFFRFreducedOrder, as one .npz of plain arrays (np.load with
allow_pickle=False reads it; nothing is pickled) whose names are the object's parameters.

ObjectFFRFreducedOrder (Exudyn 1.13 item reference; Zwölfer & Gerstmayr, "The nodal-based
floating frame of reference formulation with modal reduction", Acta Mech. 232 (2021)) takes
the mode basis Ψ (3n × m, dof 3i+k), the reference positions x̄ (3n), the reduced M, K, D and
mass-weighted products of x̄, Ψ and their skew matrices, where ṽ is the stacked 3 × 3 skew
matrix of each node's vector (ṽ w = v × w) and M = M_s ⊗ I3 the consistent mass. Each is a
contraction of the ROM's inertia invariants (docs/rom-format.md: I3 = 1ᵀ M_s Φ_k,
P0 = X_kᵀ M_s X_l, P1 = X_kᵀ M_s Φ_l, P2 = Φ_kᵀ M_s Φ_l), with ṽ[r, c] = −ε_rcs v_s:

    mPhitTPsi          = Φ_tᵀ M Ψ     = I3                                  (3, m)
    mPhitTPsiTilde     = Φ_tᵀ M Ψ̃     [c, (j,d)] = −ε_cds I3[s, j]          (3, 3m)
    mXRefTildePsi      = x̃ᵀ M Ψ       [c, j]     = −ε_rcs P1[s, r, j]       (3, m)
    mXRefTildePsiTilde = x̃ᵀ M Ψ̃       [c, (j,d)] = ε_rcs ε_rdt P1[s, t, j]  (3, 3m)
    mPsiTildePsi       = Ψ̃ᵀ M Ψ       [(i,c), j] = −ε_rcs P2[s, r, i, j]    (3m, m)
    mPsiTildePsiTilde  = Ψ̃ᵀ M Ψ̃       [(i,c), (j,d)] = ε_rcs ε_rdt P2[s, t, i, j]  (3m, 3m)
    inertia            = x̃ᵀ M x̃       = ε_rcs ε_rdt P0[s, t]  (about the body-frame origin)

so the FE matrices are not needed. Beside them: the interfaces' node sets and weights for
MarkerSuperElementRigid, and a node set whose position marker is the deformed centre of mass
(gravity as m g there: Exudyn's LoadMassProportional leaves out the torque (∫ρΦ dV q) × Aᵀg).
The layout is docs/rom-format.md, "ROMs in other tools".
"""
from __future__ import annotations

import json

import numpy as np

from contracts.files import atomic_path

FORMAT_NAME = "ffrf-exudyn"
VERSION = 1
COM_TOL = 1e-12                   # the centre-of-mass weights' residual, of the largest target entry

_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k], _EPS[_i, _k, _j] = 1.0, -1.0


def ffrf_terms(inv: dict) -> dict:
    """ObjectFFRFreducedOrder's mass-weighted terms from a ROM's invariants (the table above)."""
    I3, P0, P1, P2 = (np.asarray(inv[k], float) for k in ("I3", "P0", "P1", "P2"))
    m = I3.shape[1]
    return {
        "mass": np.float64(inv["mass"]),
        "centerOfMass": np.asarray(inv["s0"], float) / inv["mass"],
        "inertia": np.einsum("rcs,rdt,st->cd", _EPS, _EPS, P0),
        "mPhitTPsi": I3.copy(),
        "mPhitTPsiTilde": np.einsum("cds,sj->cjd", -_EPS, I3).reshape(3, 3 * m),
        "mXRefTildePsi": np.einsum("rcs,srj->cj", -_EPS, P1),
        "mXRefTildePsiTilde": np.einsum("rcs,rdt,stj->cjd", _EPS, _EPS, P1).reshape(3, 3 * m),
        "mPsiTildePsi": np.einsum("rcs,srij->icj", -_EPS, P2).reshape(3 * m, m),
        "mPsiTildePsiTilde": np.einsum("rcs,rdt,stij->icjd", _EPS, _EPS, P2).reshape(3 * m, 3 * m),
    }


def marker_weights(nodes: np.ndarray, members: np.ndarray, nodal_masses: np.ndarray, center) -> tuple:
    """(weights, offset) of a MarkerSuperElementRigid on the interface nodes `members`: the
    nodal masses normalised (the weights of ffrf's rigid fit, reduce/coupling.py) and the
    offset from their weighted mean to the interface centre (body frame)."""
    w = nodal_masses[members] / nodal_masses[members].sum()
    return w, np.asarray(center, float) - w @ nodes[members]


def centre_of_mass_weights(nodes: np.ndarray, modes: np.ndarray, mass: float, s0, I3) -> tuple:
    """(node indices, weights) whose weighted position Σ w_i (x̄_i + Φ_i q) is the deformed
    centre of mass (s0 + I3 q) / m for every q: Σ w = 1, Σ w x̄ = s0/m, Σ w Φ_i = I3/m. The
    least-norm solution on evenly spread nodes, twice as many as equations and more until it
    is exact (a few hundred nodes instead of all: a marker's cost grows with its nodes)."""
    n, m = len(nodes), modes.shape[1]
    Phi = modes.reshape(n, 3, m)
    target = np.concatenate([[1.0], np.asarray(s0) / mass, (np.asarray(I3) / mass).ravel()])
    k = 2 * len(target)
    while True:
        pick = np.unique(np.linspace(0, n - 1, min(k, n)).round().astype(np.int64))
        A = np.vstack([np.ones(len(pick)), nodes[pick].T, Phi[pick].reshape(len(pick), -1).T])
        w = np.linalg.lstsq(A, target, rcond=None)[0]
        if np.abs(A @ w - target).max() <= COM_TOL * np.abs(target).max() or len(pick) == n:
            return pick, w
        k *= 2


def exudyn_arrays(rom, node_sets: dict, nodal_masses: np.ndarray) -> dict:
    """Every array of the export of `rom` (contracts.rom.ROM with modes), `node_sets`: interface
    name -> its FE node indices (the ROM's node numbering), `nodal_masses` (n,) the FE model's."""
    n, m = rom.n_nodes, rom.n_modes
    out = {"referencePositions": rom.nodes.ravel(), "modeBasis": rom.modes, "massMatrixReduced": rom.M,
           "stiffnessMatrixReduced": rom.K, "dampingMatrixReduced": rom.D, **ffrf_terms(rom.invariants),
           "frequencies_hz": rom.frequencies_hz, "cells": rom.cells,
           "frame_origin_in_geometry": np.asarray(rom.frame["origin_in_geometry"], float)}
    if rom.stress_modes is not None:          # Exudyn: column 6j + c is Voigt component c of mode j
        out["outputVariableModeBasis"] = rom.stress_modes.transpose(1, 0, 2).reshape(n, 6 * m)
    for name, itf in rom.interfaces.items():
        members = np.sort(np.asarray(node_sets[name], np.int64))
        w, offset = marker_weights(rom.nodes, members, nodal_masses, itf["center"])
        out.update({f"interface.{name}.nodes": members, f"interface.{name}.weights": w,
                    f"interface.{name}.center": itf["center"], f"interface.{name}.offset": offset})
    pick, w = centre_of_mass_weights(rom.nodes, rom.modes, rom.invariants["mass"], rom.invariants["s0"],
                                     rom.invariants["I3"])
    out["gravity.nodes"], out["gravity.weights"] = pick, w
    return out


def metadata(rom) -> dict:
    """The export's description, stored as the JSON text array `meta`."""
    return {"format": FORMAT_NAME, "version": VERSION, "body": rom.name, "input_hash": rom.input_hash,
            "method": rom.method, "units": "SI (m, kg, s, N, Pa)", "frame": rom.frame["description"],
            "nodes": rom.n_nodes, "modes": rom.n_modes, "order": rom.order,
            "interfaces": {k: v["coupling"] for k, v in rom.interfaces.items()},
            "cells_node_order": "dolfinx (docs/rom-format.md, /cells)",
            "schema": "docs/rom-format.md, section 'ROMs in other tools'"}


def write_exudyn(path, arrays: dict, meta: dict):
    """One .npz at `path` (written atomically, named exactly `path`), no object arrays."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:                       # a file object: np.savez adds no suffix
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
    return path
