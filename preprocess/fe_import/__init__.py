"""FE models exported by other codes (Abaqus, CalculiX, ANSYS, Nastran) as FE bodies: the preprocess stage's
route for a body with `fe_model` instead of geometry (contracts/scene.py FE_MODEL).

    body = import_body_model(scene, "block")      # an FEBody, as build_body_model returns

Files are read here (the edge); inp, abaqus, calculix and ansys parse their text, ansys_full
MAPDL's binary .full, nastran reads its deck with pyNastran, fe_body turns the arrays into the
FEBody's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.hashing import body_input_hash
from contracts.progress import Progress
from contracts.scene import FE_UNIT_SYSTEMS, Scene

from ..body_model import FEBody
from ..interfaces import select_interfaces
from . import abaqus, ansys, ansys_full, calculix, nastran
from .elastic import stress_material
from .fe_body import (body_cells, check_density, element_cells, global_matrix, lumped_inertia_gap,
                      mass_rank_deficit, node_coordinates, node_set_indices, oriented, scalar_mass, tet_volume)
from .inp import deck_material, parse_deck

REGION = "fe_model"              # the one region of an imported body (no material per cell)
HELD_SET = "D"                   # the node set of a .full's constrained nodes (MAPDL's D command)


def _path(scene: Scene, fe: dict, key: str, where: str) -> str:
    """The path of the file `fe_model.<key>` names, refused unless it is a file."""
    path = scene.resolve(fe[key])
    if not path.is_file():
        raise InputError(f"{where}.fe_model.{key}", str(path), "does not exist" if not path.exists() else "is not a file")
    return str(path)


def _read(scene: Scene, fe: dict, key: str, where: str) -> tuple[str, str]:
    """(text, path) of the file `fe_model.<key>` names."""
    path = Path(_path(scene, fe, key, where))
    field = f"{where}.fe_model.{key}"
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(field, str(path), f"cannot be read as text ({e})") from None


def _read_bytes(scene: Scene, fe: dict, key: str, where: str) -> tuple[bytes, str]:
    """(bytes, path) of the binary file `fe_model.<key>` names."""
    path = Path(_path(scene, fe, key, where))
    try:
        return path.read_bytes(), str(path)
    except OSError as e:
        raise InputError(f"{where}.fe_model.{key}", str(path), f"cannot be read ({e})") from None


def _matrix_files(scene: Scene, fe: dict, where: str) -> tuple[dict, dict]:
    """({stiffness, mass: (text, path)}, {stiffness, mass: path}) of the matrices' text files."""
    files = {key: _read(scene, fe, key, where) for key in ("stiffness", "mass")}
    return files, {key: path for key, (_, path) in files.items()}


def _export(scene: Scene, fe: dict, where: str) -> tuple:
    """(deck of nodes and elements, the fe_model key of the mesh's file, {stiffness, mass:
    EntryList}, {stiffness, mass: the path each came from}, labels of the nodes the export
    holds without their stiffness and mass: MAPDL's D in a .full) of an export, by its format."""
    none = np.zeros(0, dtype=np.int64)
    kind = fe["format"]
    if kind == "nastran":                          # one deck: the matrices are its DMIG cards
        bdf = _read(scene, fe, "bdf", where)[1]
        model = nastran.read_model(bdf, f"{where}.fe_model")
        if "op4" in fe:                            # or an OP4 file of them, rows in GRID order
            op4 = _path(scene, fe, "op4", where)
            matrices = nastran.read_op4(op4, f"{where}.fe_model.op4")
            entries = {k: nastran.op4_entries(model, matrices, fe[f"{k}_op4"], f"{where}.fe_model.{k}_op4", op4)
                       for k in ("stiffness", "mass")}
            return nastran.deck(model, f"{where}.fe_model"), "bdf", entries, {"stiffness": op4, "mass": op4}, none
        entries = {k: nastran.dmig_entries(model, fe[f"{k}_dmig"], f"{where}.fe_model.{k}_dmig")
                   for k in ("stiffness", "mass")}
        return nastran.deck(model, f"{where}.fe_model"), "bdf", entries, {"stiffness": bdf, "mass": bdf}, none
    if kind == "ansys":
        deck = ansys.deck(_read(scene, fe, "nodes", where)[0], _read(scene, fe, "elements", where)[0],
                          f"{where}.fe_model")
        if "full" in fe:                           # MAPDL's binary .full: K, M and each row's node and DOF
            data, path = _read_bytes(scene, fe, "full", where)
            field = f"{where}.fe_model.full"
            K, M, held = ansys_full.entries(ansys_full.read_full(data, field, path), field, path)
            if len(held):                          # the held nodes as a node set, to hold them by
                deck.nsets[HELD_SET] = held
            return deck, "elements", {"stiffness": K, "mass": M}, {"stiffness": path, "mass": path}, held
        files, paths = _matrix_files(scene, fe, where)
        blocks = ansys.parse_dof_map(_read(scene, fe, "dof_map", where)[0], f"{where}.fe_model.dof_map")
        entries = {key: ansys.entries(ansys.parse_matrix_market(t, f"{where}.fe_model.{key}"), blocks,
                                      f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
        return deck, "elements", entries, paths, none
    files, paths = _matrix_files(scene, fe, where)
    deck = parse_deck(_read(scene, fe, "inp", where)[0], f"{where}.fe_model.inp")
    if kind == "abaqus":
        entries = {key: abaqus.parse_mtx(t, deck.labels, f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
    else:
        dof = calculix.parse_dof(_read(scene, fe, "dof", where)[0], f"{where}.fe_model.dof")
        entries = {key: calculix.parse_matrix(t, dof, f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
    return deck, "inp", entries, paths, none


def _stated_material(fe: dict, deck, where: str, unit: tuple) -> tuple[dict | None, str]:
    """({E, nu (SI), source, field} of the declared fe_model.material, else of the file's one
    isotropic material, else None; why the file's is not taken, when it states one that is not)."""
    if "material" in fe:
        m = fe["material"]
        return {"E": m["E"], "nu": m["nu"], "source": "declared (fe_model.material)",
                "field": f"{where}.fe_model.material"}, ""
    found = deck_material(deck)
    if isinstance(found, tuple):
        length, _, force = unit
        return {"E": found[0] * force / length ** 2, "nu": found[1], "source": "of the deck (*ELASTIC)",
                "field": f"{where}.fe_model.inp"}, ""
    return None, f" (the deck's material is not used: {found})" if isinstance(found, str) else ""


def import_body_model(scene: Scene, name: str, progress: Progress | None = None) -> FEBody:
    """The FEBody of body `name`'s exported FE model, in SI units."""
    progress = progress or Progress(enabled=False)
    body = scene.body(name)
    fe, where = body["fe_model"], f"bodies.{name}"
    with progress.stage("import", f"reading the {fe['format']} export of {name}"):
        deck, mesh_key, entries, paths, held_labels = _export(scene, fe, where)
        labels, cells, order = body_cells(deck, f"{where}.fe_model.{mesh_key}")
        K, M = (global_matrix(entries[k], labels, deck.labels, f"{where}.fe_model.{k}", paths[k])
                for k in ("stiffness", "mass"))
    length, mass, force = FE_UNIT_SYSTEMS[fe["unit"]]
    elements = element_cells(deck, labels)
    X = node_coordinates(deck, labels)                  # in the file's length unit
    held = np.flatnonzero(np.isin(labels, held_labels))
    if len(held):
        M, rho, fit = ansys_full.held_mass(M, held, X, elements,
                                           f"{where}.fe_model.full", paths["mass"])
        progress.say(f"  note: {name} is held at {len(held)} nodes (D, node set '{HELD_SET}'): the file has no "
                     f"stiffness or mass for them; their mass is its elements' at the density its M fits, "
                     f"{rho:.6g} ({rho * mass / length ** 3:.6g} kg/m³; fit {fit:.1e}); K stays without them, so "
                     f"only a Craig–Bampton frame holding them reduces it")
    nodes = X * length
    K = K * (force / length)
    M_s = scalar_mass(M, f"{where}.fe_model.mass", paths["mass"]) * mass
    if deck.density is not None:
        check_density(M_s, nodes, elements, deck.density * mass / length ** 3, f"{where}.fe_model.mass", paths["mass"])
    deficit = mass_rank_deficit(M_s)
    if deficit:
        progress.say(f"  note: {name}'s mass matrix is singular (about {3 * deficit} of {3 * len(nodes)} DOFs "
                     "without mass, e.g. a reduced mass quadrature): positive semi-definite, which the "
                     "eigensolve's negative shift allows; modes without mass are not kept")
    if order == 1:
        cells = oriented(nodes, cells)
    interfaces = select_interfaces(nodes, body.get("interfaces", {}), {}, where,
                                   node_sets=node_set_indices(deck, labels))
    gap = lumped_inertia_gap(M_s, nodes, elements)
    if gap is not None:
        progress.say(f"  note: {name}'s mass matrix is lumped (diagonal): mass and centre of mass are exact, the "
                     f"inertia shape integrals approximate: its inertia differs by {gap:.2g} (largest entry, "
                     "relative) from its elements' at uniform density")
    if len(held):                                 # the material is checked against K's whole rows
        elastic, note = {}, "stresses not available: K has no rows for its held nodes to check a material against"
    else:
        stated, ignored = _stated_material(fe, deck, where, FE_UNIT_SYSTEMS[fe["unit"]])
        elastic, note = stress_material(K.tocsr(), nodes, elements, stated)
        note += ignored if not elastic else ""
    progress.say(f"  note: {name}: {note}")
    return FEBody(name=name, order=order, nodes=nodes, cells=cells.astype(np.int64),
                  cell_regions=np.zeros(len(cells), dtype=np.int32), regions={REGION: 0}, materials={},
                  M_s=M_s, K=K.tocsr(), interfaces=interfaces, volume=tet_volume(nodes, cells), cad_volume=None,
                  quality={}, input_hash=body_input_hash(scene, body), timings=dict(progress.times),
                  elements=elements, elastic=elastic, stress_note=note, held_nodes=held)
