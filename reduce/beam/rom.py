"""A beam model's ROM: reference conditions -> modes -> invariants -> ROM file and summary.

Same ROM schema as the solid route, so multibody is unchanged. numpy/scipy only.

The one call into preprocess is build_beam_model; the rest works on the BeamModel it returns.
ROM contents: nodes = the model's sample points along the centreline (body frame) with their
translation rows (3 per node, `modes`); order 0 and no cells; interfaces "start", "end",
"mid" (arc-length midpoint), "vertex<i>" at interior centreline points and every named
`points` entry (attached to the nearest section, rigidly offset), each with Phi_t and Phi_r
from the nodal translations and rotations (slopes).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from contracts.cache import cache_path
from contracts.errors import InputError
from contracts.hashing import beam_input_hash, rom_input_hash
from contracts.isotropic import lame
from contracts.progress import Progress
from contracts.rom import ROM, load_case_names, write_rom
from contracts.scene import Scene
from preprocess.beam import build_beam_model, sample_strains

from ..invariants import mass_properties
from ..modal_basis import damping_matrix
from ..mode_selection import AUTO_MAX, keep_excited, residual_flexibility
from . import geometric_stiffness as bgs
from .invariants import beam_invariants
from .modes import available_modes, constrained_modes
from .reference_conditions import reference_matrix, rigid_modes, scene_conditions, translated


def build_beam_rom(scene: Scene, name: str, progress: Progress | None = None):
    """(ROM, info) of beam body `name`: the whole beam route in memory."""
    progress = progress or Progress(enabled=False)
    b = scene.body(name)
    where = f"bodies.{name}"
    red = b.get("reduction")
    if red is None:
        raise InputError(f"{where}.reduction", None, "a flexible beam needs reduction = { method = 'modes', modes = ... }")
    if red["method"] not in ("modes", "free-free"):
        raise InputError(f"{where}.reduction.method", red["method"], "allowed for a beam: modes, free-free")
    with progress.stage("beam", f"beam elements of {name}") as info:
        model = build_beam_model(scene, name)
        info["done"] = f"{len(model.elements)} {model.kind} elements, {model.n_dofs} nodal coordinates"
    free, conds, comps, text = scene_conditions(b, model, where)
    origin = model.center_of_mass if free else np.zeros(3)
    if free:
        B2, R = sp.identity(model.n_dofs, format="csr"), rigid_modes(model.kind, model.nodes - origin)
    else:
        B2, R = reference_matrix(model.n_dofs, model.dofs_per_node, conds), None
    rows = {itf: (site.T, site.R) for itf, site in model.interfaces.items()}
    loaded = {k: v for k, v in rows.items() if k not in bgs.frame_points(comps, model.kind)}
    cases = load_case_names(loaded)        # unit load cases: residual flexibility, "auto", K_G
    F = np.hstack([bgs.inertial_loads(model, origin), bgs.interface_loads(loaded, model.n_dofs)])
    U = bgs.static_solution(model, F, B2, free, origin)
    auto = red["modes"] == "auto"
    with progress.stage("modes", f"modes of {name}") as info:
        wanted = min(AUTO_MAX, available_modes(B2.shape[1], 0 if R is None else R.shape[1])) if auto \
            else red["modes"]
        lam, Phi, solver = constrained_modes(model.K, model.M, B2, wanted, R, f"{where}.reduction.modes")
        info["done"] = f"{solver}, {B2.shape[1]} constrained coordinates"
    if auto:
        lam, Phi = keep_excited(model.K, lam, Phi, U, cases, model.nodes, model.mass, red, progress, where,
                                model.sample_rows)          # judged on the centreline's translations
    omega = np.sqrt(lam)
    q0 = translated(model.q0, model.kind, model.nodes, -origin)            # about the frame origin
    inv = beam_invariants(model.S_bar, model.S_kl, q0, Phi, model.mass, model.P0_section, model.P1_section)
    modes = model.sample_rows @ Phi                                        # dof 3*i+k: component k of node i
    interfaces = {itf: {"center": site.center - origin, "coupling": "rigid", "Phi_t": site.T @ Phi,
                        "Phi_r": site.R @ Phi} for itf, site in model.interfaces.items()}
    stiffening = {}
    if red.get("geometric_stiffening"):
        with progress.stage("stiffening", f"geometric stiffness of {name}") as info:
            stiffening = {"cases": cases, "K_G": bgs.reduced_geometric_stiffness(model, U, Phi)}
            info["done"] = f"{F.shape[1]} load cases"
    Rc = residual_flexibility(model.K, lam, Phi, U)
    if free:                                           # elastic: relative to the mean axes, as Φ
        MR = np.asarray(model.M @ R)
        Rc = Rc - R @ np.linalg.solve(R.T @ MR, MR.T @ Rc)
    mp = mass_properties(inv)                                               # undeformed
    rom = ROM(
        name=name, input_hash=rom_input_hash(beam_input_hash(scene, b), red),
        method="free-free" if free else "modes",
        frame={"origin_in_geometry": origin, "axes": "geometry",
               "description": f"beam ({model.kind} Euler–Bernoulli elements): " + text,
               "reference_conditions": comps},
        order=0, nodes=model.sample_nodes - origin, cells=np.zeros((0, 4), dtype=np.int64), modes=modes,
        frequencies_hz=omega / (2 * np.pi), K=np.diag(lam), M=np.eye(len(lam)),
        D=damping_matrix(omega, red.get("rayleigh"), red.get("damping_ratio")),
        invariants=inv, interfaces=interfaces, stress_modes=None,
        mass_properties={"mass": mp["mass"], "center_of_mass": mp["center_of_mass"], "inertia": mp["inertia"]},
        geometric_stiffness=stiffening, units="SI",
        residual_flexibility={"cases": cases, "U": model.sample_rows @ Rc,
                              "interfaces": {k: site.T @ Rc for k, site in model.interfaces.items()}},
        section=_section(model, Phi))
    info = {"model": model, "Phi": Phi, "B2": B2, "eigensolver": solver, "conditions": conds}
    return rom, info


def _section(model, Phi) -> dict:
    """The ROM's section strains at its nodes (contracts.rom), for stresses at any fibre."""
    strains, frames = sample_strains(model, Phi)
    E, nu = model.material["E"], model.material["nu"]
    return {"strains": strains, "frames": frames, "E": E, "G": lame(E, nu)[1]}


def reduce_beam(scene: Scene, name: str, out=None, build_dir="build", progress: Progress | None = None) -> dict:
    """Build beam body `name`'s ROM and write it (default: its place in the build cache,
    <build_dir>/<name>-<hash>.rom.h5); the summary of docs/design.md section 3 (rom, frequencies_hz,
    modes, method, wall_s) plus the element data."""
    t0 = time.perf_counter()
    progress = progress or Progress(enabled=False)
    rom, info = build_beam_rom(scene, name, progress)
    out = Path(out) if out else cache_path(build_dir, name, rom.input_hash, "rom")
    with progress.stage("output", f"writing {out}"):
        write_rom(out, rom)
    model = info["model"]
    return {"body": name, "rom": str(out), "method": rom.method, "modes": rom.n_modes,
            "normal_modes": rom.n_modes, "constraint_modes": 0, "frequencies_hz": rom.frequencies_hz.tolist(),
            "dofs": model.n_dofs, "elements": int(len(model.elements)), "element": model.kind,
            "load_cases": len(rom.geometric_stiffness.get("cases", [])),
            "eigensolver": info["eigensolver"], "stage_s": {k: round(v, 3) for k, v in progress.times.items()},
            "wall_s": time.perf_counter() - t0}


__all__ = ["build_beam_rom", "reduce_beam"]
