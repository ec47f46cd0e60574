"""`ffrf export`: one body of a scene taken to another tool.

- `--to inp`: its FE model as a CalculiX / Abaqus deck (ffrf/export/inp.py), built through the
  build cache as `ffrf preprocess` builds it, or read from an FE body file (.fe.h5);
- `--to exudyn`: its ROM (and the FE model's interface node sets) as one .npz for Exudyn's
  ObjectFFRFreducedOrder (ffrf/export/exudyn.py), built through the cache as `ffrf reduce` does;
- `--to mbdyn`: its ROM as an MBDyn modal element's FEM file (ffrf/export/mbdyn.py, which also
  reads one back as a ROM);
- `--to sid`: its ROM as a Standard Input Data file (ffrf/export/sid.py, likewise).

What each route carries and loses: docs/rom-format.md, "ROMs in other tools".
"""
from __future__ import annotations

import time
from pathlib import Path

from contracts.errors import InputError, did_you_mean
from contracts.progress import Progress

TARGETS = ("inp", "exudyn", "mbdyn", "sid")
ROM_TARGETS = ("exudyn", "mbdyn", "sid")       # these need the ROM, not only the FE model
SUFFIX = {"inp": (".inp", "a CalculiX/Abaqus deck"), "exudyn": (".npz", "a numpy .npz archive"),
          "mbdyn": (".fem", "an MBDyn FEM file"), "sid": (".sid", "a Standard Input Data file")}


_IMPORTED = ("--to inp writes the tetrahedra and materials of a body ffrf meshed; an imported FE model is "
             "already its exporter's file; allowed: a body built from its geometry (no fe_model table)")


def check_target(to: str):
    if to not in TARGETS:
        raise InputError("--to", to, f"{did_you_mean(to, TARGETS)}allowed: {', '.join(TARGETS)}")


def _check_suffix(out, to: str):
    """The file name says what it holds (and numpy's savez would append .npz to another)."""
    suffix, what = SUFFIX[to]
    if not str(out).lower().endswith(suffix):
        raise InputError("--out", str(out), f"--to {to} writes {what}; allowed: a file ending in {suffix}")


def _flexible_solids(scene) -> str:
    names = [b["name"] for b in scene.bodies if b["type"] == "flexible" and b["model"] == "solid"]
    return ", ".join(names) or "none in this scene"


def _exportable(scene, name: str, to: str) -> dict:
    """The scene's body `name`, refused unless ffrf builds an FE model and a ROM of it."""
    b = scene.body(name)
    where = f"bodies.{name}"
    if b["type"] != "flexible":
        raise InputError(f"{where}.type", b["type"], f"--to {to} needs an FE model with elastic modes; allowed: a "
                         "flexible solid body (a rigid body has none)")
    if b["model"] != "solid":
        raise InputError(f"{where}.model", b["model"], f"--to {to} needs a tetrahedral FE model; allowed: 'solid' "
                         "(a beam body has no FE model)")
    if to == "inp" and "fe_model" in b:
        raise InputError(f"{where}.fe_model", b["fe_model"].get("format"), _IMPORTED)
    if "rom" in b:
        raise InputError(f"{where}.rom", b["rom"], f"--to {to} needs the FE model the ROM is built from; allowed: a "
                         "body built from its geometry (no rom = ... file)")
    return b


def export_body(source, body: str | None, to: str, out, build_dir="build", progress: Progress | None = None) -> dict:
    """Export body `body` of scene file `source` (or, --to inp, the FE body file `source`) to
    `out`; the summary `ffrf export --json` prints."""
    from mpi4py import MPI

    from contracts.cache import bound
    from preprocess import read_fe_body

    progress = progress or Progress(enabled=False)
    t0 = time.perf_counter()
    check_target(to)
    source = Path(source)
    if source.suffix == ".h5":
        if to != "inp":
            raise InputError("SOURCE", str(source), f"--to {to} needs a scene and --body (the ROM and its FE "
                             "model's interface node sets); allowed with an FE file (.fe.h5): --to inp")
        _check_suffix(out, to)
        fe, rom = read_fe_body(source), None
        if fe.elements:
            raise InputError("SOURCE", str(source), _IMPORTED)
    else:
        from contracts.scene import load_scene
        from ffrf.pipeline import flexible_rom
        from reduce.run import fe_model
        scene = load_scene(source)
        if body is None:
            raise InputError("--body", None, f"is required with a scene; allowed: a flexible solid body of it "
                             f"({_flexible_solids(scene)})")
        _exportable(scene, body, to)
        _check_suffix(out, to)
        fe = fe_model(scene, body, Path(build_dir), MPI.COMM_WORLD, progress)
        rom = flexible_rom(scene, scene.body(body), Path(build_dir), progress) if to in ROM_TARGETS else None
        bound(Path(build_dir), body, progress)
    with progress.stage("export", f"writing {out}"):
        if to == "inp":
            from .inp import deck_text
            note = f"FE model input hash {fe.input_hash[:12]}, Lagrange P{fe.order}"
            _write_text(out, deck_text(fe.name, fe.nodes, fe.cells, fe.cell_regions, fe.regions, fe.materials,
                                       {k: v.nodes for k, v in fe.interfaces.items()}, note))
        elif to == "mbdyn":
            from .mbdyn import write_fem
            write_fem(out, rom, fe.nodal_masses)
        elif to == "sid":
            from .sid import write_sid
            write_sid(out, rom)
        else:
            from .exudyn import exudyn_arrays, metadata, write_exudyn
            write_exudyn(out, exudyn_arrays(rom, {k: v.nodes for k, v in fe.interfaces.items()}, fe.nodal_masses),
                         metadata(rom))
    summary = {"body": fe.name, "to": to, "output": str(out), "nodes": int(len(fe.nodes)),
               "cells": int(len(fe.cells)), "order": int(fe.order), "elements": fe.element_counts(),
               "interfaces": sorted(fe.interfaces),
               "wall_s": time.perf_counter() - t0}
    if rom is not None:
        summary.update(modes=rom.n_modes, method=rom.method, frequencies_hz=rom.frequencies_hz.tolist())
    return summary


def _write_text(path, text: str):
    from contracts.files import atomic_path
    with atomic_path(path) as tmp:
        tmp.write_text(text)
